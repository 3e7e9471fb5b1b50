//! Stick-slip modes of the hybrid frictions: which mode each is in after a start or an event.
//!
//! Contract: between events every friction's mode is frozen (`mode(k)` in the tapes), so the
//! residual IDA integrates is smooth. When a switching function falls through zero (sliding:
//! the velocity reached zero; stuck: the holding force reached the static limit), or a landing
//! finds one clearly negative (a crossing IDA could not see), [`settle`] decides the new modes
//! as Modelica's event iteration does: an element that stopped is tried stuck, the point is made
//! consistent with the states held, and every stuck element whose holding force exceeds its
//! limit breaks away in the direction of that force, one at a time, until the modes agree with
//! the forces. A stuck element whose holding force cannot be found (the locked equations are
//! singular: a guard friction at the Scotch-yoke's dead centre, whose own speed passes zero
//! while the rotor turns, cannot stop it) slides on in the reversed direction. This module
//! decides modes only; the caller restarts IDA from the event point in the new modes.

use crate::solver::system::CompiledDae;

/// What [`settle`] changed.
#[derive(Debug, Default)]
pub struct Switches {
    /// (element, old mode, new mode) for every element whose mode changed.
    pub changed: Vec<(usize, f64, f64)>,
    /// Whether a branch of abs/sign/min/max changed with them (a friction's force jumps when it
    /// reverses, and with it, say, the normal force `abs(yoke.fx)` of another).
    pub branches_changed: bool,
}

/// Modes at a start: from the sign of each relative velocity, an element at exactly zero stuck,
/// then the stuck ones checked against their limits.
pub fn start(sys: &mut CompiledDae, t: f64, y: &[f64], yp: &[f64]) -> Switches {
    let n = sys.hybrid_count();
    if n == 0 {
        return Switches::default();
    }
    let values = sys.hybrid_values(t, y, yp);
    for (k, [v, _, _]) in values.into_iter().enumerate() {
        let mode = if v > 0.0 {
            1.0
        } else if v < 0.0 {
            -1.0
        } else {
            0.0
        };
        sys.set_hybrid_mode(k, mode);
    }
    settle(sys, t, y, yp, &[])
}

/// Decides the modes at an event at `t` (the point `y`, `yp`): `fired` are the elements whose
/// switching function fell through zero. Stuck elements are checked whether they fired or not,
/// as a release can overload a neighbour.
pub fn settle(sys: &mut CompiledDae, t: f64, y: &[f64], yp: &[f64], fired: &[usize]) -> Switches {
    let n = sys.hybrid_count();
    let old: Vec<f64> = (0..n).map(|k| sys.hybrid_mode(k)).collect();
    let before = sys.hybrid_values(t, y, yp);
    for &k in fired {
        if old[k] != 0.0 {
            // Sliding, and the velocity reached zero: try to stick.
            sys.set_hybrid_mode(k, 0.0);
        } else {
            // Stuck, and the holding force reached the limit: break away along it.
            sys.set_hybrid_mode(k, direction(before[k][1], before[k][0]));
        }
    }
    // Each pass frees one element, reverses those that cannot stick or corrects branches: a
    // bounded number of passes before the modes agree with the forces.
    let mut branches_changed = false;
    for _pass in 0..2 * n + 8 {
        let (mut ys, mut yps) = (y.to_vec(), yp.to_vec());
        if !consistent(sys, t, &mut ys, &mut yps) {
            // The stuck equations are singular (or the point has no solution): elements that
            // were just tried stuck slide on, reversed.
            let mut freed = false;
            for (k, &was) in old.iter().enumerate() {
                if sys.hybrid_mode(k) == 0.0 && was != 0.0 {
                    sys.set_hybrid_mode(k, -was);
                    freed = true;
                }
            }
            if !freed {
                // Stuck from before (or from the start) and singular: the first element whose
                // release makes the equations regular slides; if none does alone, all slide.
                let stuck: Vec<usize> = (0..n).filter(|&k| sys.hybrid_mode(k) == 0.0).collect();
                if stuck.is_empty() {
                    break;
                }
                let mut released = false;
                for &k in &stuck {
                    sys.set_hybrid_mode(k, direction(before[k][1], before[k][0]));
                    let (mut ys, mut yps) = (y.to_vec(), yp.to_vec());
                    if consistent(sys, t, &mut ys, &mut yps) {
                        released = true;
                        break;
                    }
                    sys.set_hybrid_mode(k, 0.0);
                }
                if !released {
                    for &k in &stuck {
                        sys.set_hybrid_mode(k, direction(before[k][1], before[k][0]));
                    }
                }
            }
            continue;
        }
        let values = sys.hybrid_values(t, &ys, &yps);
        // The stuck element most over its limit breaks away.
        let over = (0..n)
            .filter(|&k| sys.hybrid_mode(k) == 0.0)
            .filter_map(|k| {
                let [_, force, limit] = values[k];
                let excess = force.abs() - limit;
                // A static limit of zero (no normal force) holds nothing, not even a zero
                // force: stuck there, the equations would pin a motion no force decides.
                let holds_nothing = limit.is_nan() || limit <= 0.0;
                (excess > 0.0 || holds_nothing || !force.is_finite())
                    .then_some((k, excess / limit.max(f64::MIN_POSITIVE)))
            })
            .max_by(|a, b| a.1.total_cmp(&b.1));
        match over {
            Some((k, _)) => {
                let [v, force, _] = values[k];
                // An element that was sliding and stopped either sticks or reverses: the force
                // that would hold it is f_hold = f - a/W (a its acceleration with the old force,
                // W = da/df < 0), below the old sliding force, so never the old direction.
                // Past a dead centre's root the linearisation has W > 0 and its sign says
                // nothing, which is why the direction is not read from it.
                let to = if old[k] != 0.0 {
                    -old[k]
                } else if force.is_finite() {
                    direction(force, v)
                } else {
                    direction(before[k][1], v)
                };
                sys.set_hybrid_mode(k, to);
            }
            None => {
                // The forces agree with the modes. The branches of abs/sign/min/max follow
                // their arguments at the new point, and the modes are checked again with them
                // (the mixed system of modes and forces, iterated as Modelica's event
                // iteration does).
                if sys.check_modes(t, &ys, &yps) {
                    branches_changed = true;
                    continue;
                }
                break;
            }
        }
    }
    // A sliding element that stopped and would slide on the same way is at a point the forces
    // cannot decide (its velocity is falling through zero): it reverses.
    for &k in fired {
        if old[k] != 0.0 && sys.hybrid_mode(k) == old[k] {
            sys.set_hybrid_mode(k, -old[k]);
        }
    }
    Switches {
        changed: (0..n)
            .filter(|&k| sys.hybrid_mode(k) != old[k])
            .map(|k| (k, old[k], sys.hybrid_mode(k)))
            .collect(),
        branches_changed,
    }
}

/// Makes the point consistent in the current modes (states held); false when the equations
/// have no solution there or it is not finite (a singular stuck block).
fn consistent(sys: &mut CompiledDae, t: f64, y: &mut [f64], yp: &mut [f64]) -> bool {
    sys.project_regular(t, y, yp).is_some() && y.iter().chain(yp.iter()).all(|x| x.is_finite())
}

/// The sliding direction a force drives: the friction force opposes the motion, so a holding
/// force > 0 is resisting a push forward. Without a force, the velocity's sign, else forward.
fn direction(force: f64, velocity: f64) -> f64 {
    if force > 0.0 || (force == 0.0 && velocity >= 0.0) {
        1.0
    } else {
        -1.0
    }
}

/// Elements whose switching function is below zero by more than `tolerance(k)`: crossings the
/// root finder missed (a function that started negative, or a step that jumped over a root).
/// `values` are [`CompiledDae::hybrid_values`] at the point, in the current modes.
pub fn missed(
    sys: &CompiledDae,
    values: &[[f64; 3]],
    tolerance: &dyn Fn(usize, [f64; 3]) -> f64,
) -> Vec<usize> {
    values
        .iter()
        .copied()
        .enumerate()
        .filter(|&(k, v)| CompiledDae::switching_function(sys.hybrid_mode(k), v) < -tolerance(k, v))
        .map(|(k, _)| k)
        .collect()
}
