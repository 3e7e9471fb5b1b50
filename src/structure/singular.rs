//! What is singular, said in the network's terms: the structural check before Pantelides, the
//! bound on how often an equation is differentiated, and the rank of constant blocks after BLT.
//!
//! Contract: each function returns the diagnostic to report (or Ok / None when regular); none
//! changes the system.

use super::*;

/// Blocks up to this size whose coefficients are all constant are checked for rank: dense
/// elimination, at most 64^3/3 operations a block.
pub const RANK_CHECKED_UP_TO: usize = 64;

/// A block whose coefficients (for the unknowns it solves: `y'` of a differential column, `y`
/// of an algebraic one) are all constant and linearly dependent: structurally it determines its
/// unknowns, numerically it cannot, and IDA fails at its first step after a million tries (the
/// fuzzer's RC network with two open ends: two capacitors in series whose current is zero at
/// both ends). Elimination with partial pivoting after scaling rows, then columns, to a
/// largest entry of 1; a pivot under 1e-10 is a zero.
pub(super) fn singular_constant_block(
    blocks: &Blocks,
    jacobian: &[JacEntry],
    differential: &[bool],
    equations: &[usize],
    y_vars: &[usize],
    dae: &Dae,
) -> Option<Diagnostic> {
    let n = differential.len();
    let mut row_start = vec![0usize; n + 1];
    for j in jacobian {
        row_start[j.row as usize + 1] += 1;
    }
    for r in 0..n {
        row_start[r + 1] += row_start[r];
    }
    let mut at = vec![usize::MAX; n];
    for b in 0..blocks.len() {
        let (rows, cols) = (blocks.rows.of(b), blocks.cols.of(b));
        let m = cols.len();
        if m == 0 || m > RANK_CHECKED_UP_TO || rows.len() != m {
            continue;
        }
        for (i, &c) in cols.iter().enumerate() {
            at[c as usize] = i;
        }
        let mut a = vec![0.0f64; m * m];
        let mut constant = true;
        'rows: for (i, &r) in rows.iter().enumerate() {
            for j in &jacobian[row_start[r as usize]..row_start[r as usize + 1]] {
                let col = j.col as usize;
                let Some(&k) = at.get(col).filter(|&&k| k != usize::MAX) else {
                    continue;
                };
                let part = if differential[col] { &j.dyp } else { &j.dy };
                match part {
                    Some(Partial::Const(v)) => a[i * m + k] += v,
                    Some(Partial::Expr(_)) => {
                        constant = false;
                        break 'rows;
                    }
                    None => {}
                }
            }
        }
        for &c in cols {
            at[c as usize] = usize::MAX;
        }
        if !constant || full_rank(&mut a, m) {
            continue;
        }
        let name = |c: u32| {
            let v = &dae.variables[y_vars[c as usize]].name;
            if differential[c as usize] {
                format!("der({v})")
            } else {
                v.clone()
            }
        };
        let unknowns: Vec<String> = cols.iter().map(|&c| format!("`{}`", name(c))).collect();
        let origins: Vec<String> = rows
            .iter()
            .map(|&r| {
                format!(
                    "`{}`",
                    dae.describe_origin(&dae.equations[equations[r as usize]].origin)
                )
            })
            .collect();
        return Some(
            Diagnostic::error(
                Code::StructurallySingular,
                format!(
                    "the equations {} cannot determine {}: their coefficients are constant and linearly dependent",
                    origins.join(", "),
                    unknowns.join(", ")
                ),
            )
            .with_note("the network fixes only a combination of these unknowns: typically storage elements in series whose current (force) is held at zero, or sources that fix the same value twice")
            .help("look for open ends (W302) and elements in series with nothing to carry their through value"),
        );
    }
    None
}

/// Whether the m x m matrix `a` (row-major, overwritten) has full rank.
fn full_rank(a: &mut [f64], m: usize) -> bool {
    for i in 0..m {
        let scale = a[i * m..(i + 1) * m]
            .iter()
            .fold(0.0f64, |s, x| s.max(x.abs()));
        // A zero row, or one with a NaN or an infinity, has no rank to speak of.
        if scale == 0.0 || !scale.is_finite() {
            return false;
        }
        a[i * m..(i + 1) * m].iter_mut().for_each(|x| *x /= scale);
    }
    // Then the columns: SI coefficients span many decades (a 1 pF capacitor's column is 1e-12
    // where a resistor's is 1e-3), and exact dependence survives any scaling.
    for j in 0..m {
        let scale = (0..m).fold(0.0f64, |s, i| s.max(a[i * m + j].abs()));
        if scale == 0.0 {
            return false;
        }
        (0..m).for_each(|i| a[i * m + j] /= scale);
    }
    for k in 0..m {
        let p = (k..m)
            .max_by(|&x, &y| a[x * m + k].abs().total_cmp(&a[y * m + k].abs()))
            .unwrap_or(k);
        let pivot = a[p * m + k].abs();
        if pivot <= 1e-10 || pivot.is_nan() {
            return false;
        }
        if p != k {
            for c in 0..m {
                a.swap(k * m + c, p * m + c);
            }
        }
        for r in k + 1..m {
            let f = a[r * m + k] / a[k * m + k];
            if f != 0.0 {
                for c in k..m {
                    a[r * m + c] -= f * a[k * m + c];
                }
            }
        }
    }
    true
}

/// The most times index reduction differentiates one equation. A lumped network's constraints
/// need at most three (positions, then velocities, then accelerations); the fuzzer found a
/// model (a free shaft between a spring and an inertia, behind a friction with no force) that
/// passed the structural check and whose equations were differentiated without end, each
/// derivative larger than the last: it hung `bondsim check`.
pub const MAX_DIFFERENTIATIONS: u32 = 6;

pub(super) fn too_many_differentiations(dae: &Dae, l: usize, order: u32) -> Diagnostic {
    let mut root = l;
    while let EqOrigin::Differentiated(parent) = dae.equations[root].origin {
        root = parent;
    }
    Diagnostic::error(
        Code::StructurallySingular,
        format!(
            "index reduction would differentiate `{}` {order} times: a network needs at most {MAX_DIFFERENTIATIONS}",
            dae.describe_origin(&dae.equations[root].origin)
        ),
    )
    .with_note("part of the network is not determined: a node whose speed only appears as a difference, or elements that carry no force between parts that need one")
    .help("look for a node that nothing ties to the ground or to a mass (W301, W302 and the other warnings point there)")
}

/// Structural regularity: every equation can be matched to a distinct variable, a variable and
/// its derivative counting as one. Pantelides' algorithm terminates exactly when this holds.
pub(super) fn check_structure(
    dae: &Dae,
    links: &Links,
    has_alias: &[bool],
    active: &[usize],
    inc: &graph::Compressed,
    m: &Checked,
) -> Result<(), Vec<Diagnostic>> {
    let base = |mut k: usize| {
        while let Some(p) = links.der_of(k) {
            k = p;
        }
        k
    };
    let cols: Vec<usize> = (0..dae.variables.len())
        .filter(|&k| !has_alias[k] && links.der_of(k).is_none())
        .collect();
    let mut col_index = vec![usize::MAX; dae.variables.len()];
    for (i, &k) in cols.iter().enumerate() {
        col_index[k] = i;
    }
    // Each variable's column is that of the variable it is a derivative of, at any depth: found
    // once per variable, in order (per incidence, the walk was a cache miss each at 10^5
    // masses). A derivative usually comes after its variable, whose column is then known.
    let mut base_col = vec![usize::MAX; dae.variables.len()];
    for k in 0..dae.variables.len() {
        base_col[k] = match links.der_of(k) {
            None => col_index[k],
            Some(p) if p < k => base_col[p],
            Some(_) => col_index[base(k)],
        };
    }
    let mut rows = graph::Compressed::with_capacity(active.len(), 4 * active.len());
    for &e in active {
        rows.push(
            inc.of(e)
                .iter()
                .map(|&k| base_col[k as usize])
                .filter(|&c| c != usize::MAX),
        );
        rows.sort_last();
    }
    let (row_of_col, col_of_row) = graph::max_matching(&rows, cols.len());
    let unmatched_rows: Vec<usize> = (0..rows.nodes())
        .filter(|&r| col_of_row[r] == graph::NONE)
        .collect();
    let unmatched_cols: Vec<usize> = (0..cols.len())
        .filter(|&c| row_of_col[c] == graph::NONE)
        .collect();
    if unmatched_rows.is_empty() && unmatched_cols.is_empty() {
        return Ok(());
    }
    let mut diags = Vec::new();
    let mut col_rows: Vec<Vec<u32>> = vec![Vec::new(); cols.len()];
    for r in 0..rows.nodes() {
        for &c in rows.of(r) {
            col_rows[c as usize].push(r as u32);
        }
    }
    // Over-determined part: alternating paths from unmatched equations (equation -> its
    // variables -> the equations they are matched to); under-determined: from unmatched
    // variables the other way round.
    if !unmatched_rows.is_empty() {
        let (seen_r, seen_c) = alternating_reach(&unmatched_rows, &rows, &row_of_col, cols.len());
        let eqs: Vec<usize> = (0..rows.nodes())
            .filter(|&r| seen_r[r])
            .map(|r| active[r])
            .collect();
        let vars: Vec<usize> = (0..cols.len())
            .filter(|&c| seen_c[c])
            .map(|c| cols[c])
            .collect();
        diags.push(singular_diagnostic(dae, m, &eqs, &vars, true));
    }
    if !unmatched_cols.is_empty() {
        let (seen_c, seen_r) =
            alternating_reach(&unmatched_cols, &col_rows, &col_of_row, rows.nodes());
        let eqs: Vec<usize> = (0..rows.nodes())
            .filter(|&r| seen_r[r])
            .map(|r| active[r])
            .collect();
        let vars: Vec<usize> = (0..cols.len())
            .filter(|&c| seen_c[c])
            .map(|c| cols[c])
            .collect();
        let mut d = singular_diagnostic(dae, m, &eqs, &vars, false);
        if !unmatched_rows.is_empty() {
            d = d.help("this is the other side of the over-determination above: removing the extra constraint gives these unknowns their equation back");
        }
        diags.push(d);
    }
    Err(diags)
}

/// From `starts` (one side of a bipartite graph), alternate: a node to its neighbours
/// (`adjacent`), a neighbour to the node it is matched to (`matched_of`). Returns which nodes of
/// each side were reached (starts' side, other side).
fn alternating_reach<A: Adjacency + ?Sized>(
    starts: &[usize],
    adjacent: &A,
    matched_of: &[u32],
    other_len: usize,
) -> (Vec<bool>, Vec<bool>) {
    let mut seen = vec![false; adjacent.nodes()];
    let mut seen_other = vec![false; other_len];
    let mut queue: Vec<usize> = starts.to_vec();
    for &s in starts {
        seen[s] = true;
    }
    while let Some(a) = queue.pop() {
        for &b in adjacent.of(a) {
            let b = b as usize;
            if !seen_other[b] {
                seen_other[b] = true;
                if let Some(a2) = graph::some(matched_of[b]) {
                    if !seen[a2] {
                        seen[a2] = true;
                        queue.push(a2);
                    }
                }
            }
        }
    }
    (seen, seen_other)
}

/// The components and nodes behind a set of equations and variables, in file order.
pub(super) fn network_terms(dae: &Dae, eqs: &[usize], vars: &[usize]) -> (Vec<usize>, Vec<usize>) {
    let mut comps = Vec::new();
    let mut nodes = Vec::new();
    for &e in eqs {
        match &dae.equations[e].origin {
            EqOrigin::Component { comp, .. } => comps.push(*comp),
            EqOrigin::Node(n) => nodes.push(*n),
            _ => {}
        }
    }
    for &v in vars {
        match &dae.variables[v].origin {
            VarOrigin::Component { comp, .. } => comps.push(*comp),
            VarOrigin::Node(n) => nodes.push(*n),
            VarOrigin::Derivative(_) => {}
        }
    }
    comps.sort_unstable();
    comps.dedup();
    nodes.sort_unstable();
    nodes.dedup();
    (comps, nodes)
}

pub(super) fn singular_diagnostic(
    dae: &Dae,
    m: &Checked,
    eqs: &[usize],
    vars: &[usize],
    over: bool,
) -> Diagnostic {
    let (comps, nodes) = network_terms(dae, eqs, vars);
    let quote = |v: &[String]| {
        v.iter()
            .map(|s| format!("`{s}`"))
            .collect::<Vec<_>>()
            .join(", ")
    };
    let comp_names: Vec<String> = comps
        .iter()
        .map(|&c| dae.component_names[c].clone())
        .collect();
    let node_names: Vec<String> = nodes.iter().map(|&n| dae.node_names[n].clone()).collect();
    let var_names: Vec<String> = vars
        .iter()
        .map(|&v| dae.variables[v].name.clone())
        .collect();
    let place = match (comp_names.is_empty(), node_names.is_empty()) {
        (false, false) => format!(
            "components {} at nodes {}",
            quote(&comp_names),
            quote(&node_names)
        ),
        (false, true) => format!("components {}", quote(&comp_names)),
        (true, false) => format!("nodes {}", quote(&node_names)),
        (true, true) => "the model".into(),
    };
    let message = if over {
        format!(
            "the model is over-determined: {} of {place} {} only {} ({})",
            crate::output::counted(eqs.len(), "equation"),
            if eqs.len() == 1 {
                "constrains"
            } else {
                "constrain"
            },
            crate::output::counted(vars.len(), "unknown"),
            quote(&var_names)
        )
    } else {
        format!(
            "the model is under-determined: nothing fixes {} of {place} ({}, {})",
            quote(&var_names),
            crate::output::counted(vars.len(), "unknown"),
            crate::output::counted(eqs.len(), "equation")
        )
    };
    let mut d = Diagnostic::error(Code::StructurallySingular, message);
    if let Some(&c) = comps.first() {
        d = d.at_loc(&m.components[c].name_loc);
    }
    for &e in eqs.iter().take(8) {
        let eq = &dae.equations[e];
        d = d.with_note(format!(
            "{}: {} = {}",
            dae.describe_origin(&eq.origin),
            dae.show(&eq.lhs),
            dae.show(&eq.rhs)
        ));
    }
    d.help(if over {
        "two elements impose the same across or through value (for example two sources fixing the same velocity through a transformer): remove one, or put a compliance (spring, resistor) between them"
    } else {
        "a part of the network is left free: connect it to a reference through an element that fixes its value, or remove it"
    })
}

#[cfg(test)]
mod tests {
    use super::full_rank;

    /// A 1 pF column beside a resistor's is regular (scaled by rows alone it looked singular);
    /// two capacitors in series with no current, the fuzzer's block, are not.
    #[test]
    fn rank_is_judged_after_scaling_rows_and_columns() {
        assert!(full_rank(&mut [1e-12, 1.0, 0.0, 1e-3], 2));
        assert!(full_rank(&mut [1e-12, 0.0, 0.0, 1e3], 2));
        assert!(!full_rank(&mut [1e-6, -1e-6, -1e-6, 1e-6], 2));
        assert!(!full_rank(
            &mut [1.0, 2.0, 3.0, 2.0, 4.0, 6.0, 0.0, 1.0, 5.0],
            3
        ));
        assert!(!full_rank(&mut [0.0, 0.0, 1.0, 1.0], 2));
        assert!(!full_rank(&mut [f64::NAN, 1.0, 1.0, 1.0], 2));
    }
}
