//! The build chain: IDA from the vendored, statically linked SUNDIALS solves a small DAE.

use bondsim::solver::{Dae, Ida, Options, Recoverable};

/// y0' = -y0 (differential), 0 = y1 - 2*y0 (algebraic); y0(0) = 1.
struct Decay;

impl Dae for Decay {
    fn size(&self) -> usize {
        2
    }
    fn residual(
        &mut self,
        _t: f64,
        y: &[f64],
        yp: &[f64],
        r: &mut [f64],
    ) -> Result<(), Recoverable> {
        r[0] = yp[0] + y[0];
        r[1] = y[1] - 2.0 * y[0];
        Ok(())
    }
    fn jacobian(
        &mut self,
        _t: f64,
        cj: f64,
        _y: &[f64],
        _yp: &[f64],
        jac: &mut [f64],
    ) -> Option<Result<(), Recoverable>> {
        // Column-major: jac[row + 2*col].
        jac.copy_from_slice(&[cj + 1.0, -2.0, 0.0, 1.0]);
        Some(Ok(()))
    }
}

#[test]
fn ida_solves_a_small_dae_to_its_closed_form() {
    let mut finals = Vec::new();
    for exact in [false, true] {
        // Inconsistent start values on purpose: IDACalcIC must correct y1 and y0'.
        let mut ida = Ida::new(
            Decay,
            0.0,
            &[1.0, 0.0],
            &[0.0, 0.0],
            &[true, false],
            &Options::new(2, 1e-8, 1e-10),
            exact,
        )
        .unwrap();
        ida.calc_ic(1e-3).unwrap();
        assert!(
            (ida.y()[1] - 2.0).abs() < 1e-9,
            "IDACalcIC fixed the algebraic unknown"
        );
        assert!((ida.yp()[0] + 1.0).abs() < 1e-9, "and the derivative");
        for k in 1..=10 {
            let t = 0.1 * k as f64;
            let reached = ida.solve_to(t).unwrap();
            assert_eq!(reached, t);
            let exact_y = (-t).exp();
            assert!(
                (ida.y()[0] - exact_y).abs() < 1e-6 * exact_y,
                "t = {t}: {} vs {exact_y}",
                ida.y()[0]
            );
            assert!((ida.y()[1] - 2.0 * ida.y()[0]).abs() < 1e-9);
        }
        let stats = ida.stats();
        assert!(stats.steps > 10 && stats.residual_evals > stats.steps);
        finals.push(ida.y()[0]);
    }
    // The exact Jacobian and IDA's difference quotients converge to the same answer.
    assert!((finals[0] - finals[1]).abs() < 1e-8);
}

/// A residual that panics: the panic must come back to the caller, not abort the process.
struct Panics;
impl Dae for Panics {
    fn size(&self) -> usize {
        1
    }
    fn residual(
        &mut self,
        t: f64,
        _y: &[f64],
        _yp: &[f64],
        _r: &mut [f64],
    ) -> Result<(), Recoverable> {
        if t > 0.5 {
            panic!("residual exploded at t = {t}");
        }
        Ok(())
    }
}

#[test]
fn a_panic_in_a_callback_is_resumed_after_ida_returns() {
    let result = std::panic::catch_unwind(|| {
        let mut ida = Ida::new(
            Panics,
            0.0,
            &[0.0],
            &[0.0],
            &[true],
            &Options::new(1, 1e-6, 1e-8),
            false,
        )
        .unwrap();
        let _ = ida.solve_to(1.0);
    });
    let payload = result.expect_err("the panic propagates");
    let msg = payload
        .downcast_ref::<String>()
        .cloned()
        .unwrap_or_default();
    assert!(msg.contains("residual exploded"), "{msg}");
}

/// y' = 1/(1 - t) blows up at t = 1: IDA must fail with the time, not crash.
struct Blows;
impl Dae for Blows {
    fn size(&self) -> usize {
        1
    }
    fn residual(
        &mut self,
        t: f64,
        _y: &[f64],
        yp: &[f64],
        r: &mut [f64],
    ) -> Result<(), Recoverable> {
        r[0] = yp[0] - 1.0 / (1.0 - t).powi(3);
        Ok(())
    }
}

#[test]
fn a_solver_failure_says_when() {
    let mut ida = Ida::new(
        Blows,
        0.0,
        &[0.5],
        &[1.0],
        &[true],
        &Options::new(1, 1e-6, 1e-8),
        false,
    )
    .unwrap();
    let err = ida.solve_to(2.0).unwrap_err();
    match &err {
        bondsim::solver::IdaError::Failed { t, .. } => assert!(*t > 0.9 && *t <= 1.0, "{err}"),
        other => panic!("unexpected {other}"),
    }
    assert!(err.to_string().contains("t = "), "{err}");
}

/// Decay with an event function: y0 = e^-t crosses 1/2 at t = ln 2.
struct DecayWithRoot;

impl Dae for DecayWithRoot {
    fn size(&self) -> usize {
        2
    }
    fn residual(
        &mut self,
        t: f64,
        y: &[f64],
        yp: &[f64],
        r: &mut [f64],
    ) -> Result<(), Recoverable> {
        Decay.residual(t, y, yp, r)
    }
    fn root_count(&self) -> usize {
        1
    }
    fn roots(&mut self, _t: f64, y: &[f64], _yp: &[f64], g: &mut [f64]) {
        g[0] = y[0] - 0.5;
    }
}

fn decay_with_root(opts: &Options) -> Ida<DecayWithRoot> {
    Ida::new(
        DecayWithRoot,
        0.0,
        &[1.0, 2.0],
        &[-1.0, 0.0],
        &[true, false],
        opts,
        false,
    )
    .unwrap()
}

/// `solve_until` steps IDA one step at a time and lands inside the steps: each landing is the
/// solution there (not the values of an earlier landing or of the root), a root beyond the
/// landing asked for comes at the landing after it, a stop time stops it, and the step limit
/// counts the steps between two landings.
#[test]
fn landings_inside_steps_roots_and_stop_times_come_in_time_order() {
    let mut opts = Options::new(2, 1e-8, 1e-10);
    // Long steps: several landings fall inside one.
    opts.max_step = Some(0.4);
    let mut ida = decay_with_root(&opts);
    let close = |ida: &Ida<DecayWithRoot>, t: f64| {
        let exact = (-t).exp();
        assert!(
            (ida.y()[0] - exact).abs() < 1e-6 * exact,
            "at {t}: {:?}",
            ida.y()
        );
        assert!(
            (ida.yp()[0] + exact).abs() < 1e-5 * exact,
            "y' at {t}: {:?}",
            ida.yp()
        );
    };
    let mut landed = Vec::new();
    for k in 1..=12 {
        let tout = 0.1 * k as f64;
        loop {
            let reached = ida.solve_until(tout).unwrap();
            close(&ida, reached.t);
            landed.push((reached.t, reached.root));
            if !reached.root {
                assert_eq!(reached.t, tout);
                break;
            }
        }
    }
    let root = std::f64::consts::LN_2;
    let roots: Vec<f64> = landed.iter().filter(|l| l.1).map(|l| l.0).collect();
    assert_eq!(roots.len(), 1, "{landed:?}");
    assert!((roots[0] - root).abs() < 1e-7, "root at {}", roots[0]);
    assert!(landed.windows(2).all(|w| w[0].0 < w[1].0), "{landed:?}");
    assert_eq!(landed.iter().filter(|l| !l.1).count(), 12);

    // A stop time between two landings is where the call returns; then on to the landing.
    ida.set_stop_time(1.25);
    let reached = ida.solve_until(1.3).unwrap();
    assert_eq!((reached.t, reached.root), (1.25, false));
    close(&ida, 1.25);
    ida.set_stop_time(5.0);
    assert_eq!(ida.solve_until(1.3).unwrap().t, 1.3);
    close(&ida, 1.3);
    // A landing at the stop time, right after one inside the step that ends there.
    ida.set_stop_time(1.6);
    for tout in [1.5, 1.6] {
        assert_eq!(ida.solve_until(tout).unwrap().t, tout);
        close(&ida, tout);
    }

    // The step limit counts the steps between two landings, as IDA_NORMAL's does: a hundred
    // close landings take more steps than the limit in all, one far landing more at once.
    let mut opts = Options::new(2, 1e-8, 1e-10);
    opts.max_steps = 20;
    opts.max_step = Some(1e-3);
    let mut ida = decay_with_root(&opts);
    for k in 1..=100 {
        let tout = 5e-4 * k as f64;
        assert_eq!(ida.solve_until(tout).unwrap().t, tout);
    }
    assert!(ida.stats().steps > 20, "{:?}", ida.stats());
    match ida.solve_until(1.0) {
        Err(bondsim::solver::IdaError::Failed { flag, t, .. }) => {
            assert_eq!(flag, "IDA_TOO_MUCH_WORK");
            // Twenty steps of at most 1 ms from the step that held the last landing.
            assert!(
                t > 0.05 && t <= 0.05 + 21.0 * 1e-3 + 1e-12,
                "stopped at {t}"
            );
        }
        other => panic!("expected IDA_TOO_MUCH_WORK, got {other:?}"),
    }
}
