//! Pantelides' augmenting search and the choice of dummy derivatives (Mattsson and
//! Soederlind), the structure stage's index reduction.
//!
//! Contract: [`pantelides_augment`] is one search from an equation over the highest
//! derivatives; [`select_dummies`] picks, for a set of differentiated equations, as many
//! derivatives to become algebraic as there are equations, with the reason for each.

use super::*;

/// One augmenting search of Pantelides' algorithm from equation `i` over highest derivatives.
/// Returns whether it succeeded, and the colored variables and equations when it did not.
pub(super) fn pantelides_augment(
    i: usize,
    inc: &graph::Compressed,
    highest: &[bool],
    assign: &mut [u32],
) -> (bool, Vec<usize>, Vec<usize>) {
    let free = |v: u32, assign: &[u32]| highest[v as usize] && assign[v as usize] == graph::NONE;
    // Most equations of a network find a free variable of their own at once: that first step
    // of the search below, before anything is allocated for it.
    if let Some(&v) = inc.of(i).iter().find(|&&v| free(v, assign)) {
        assign[v as usize] = i as u32;
        return (true, Vec::new(), Vec::new());
    }
    let mut vcol: Vec<usize> = Vec::new();
    let mut ecol: Vec<usize> = vec![i];
    let mut vseen = std::collections::BTreeSet::new();
    let mut stack: Vec<(usize, usize)> = vec![(i, 0)];
    let mut via: Vec<usize> = Vec::new();
    while let Some(&mut (e, ref mut pos)) = stack.last_mut() {
        if *pos == 0 {
            if let Some(&v) = inc.of(e).iter().find(|&&v| free(v, assign)) {
                assign[v as usize] = e as u32;
                for (l, &v) in via.iter().enumerate().rev() {
                    assign[v] = stack[l].0 as u32;
                }
                return (true, Vec::new(), Vec::new());
            }
        }
        let mut next = None;
        while *pos < inc.of(e).len() {
            let v = inc.of(e)[*pos] as usize;
            *pos += 1;
            if highest[v] && vseen.insert(v) {
                next = Some(v);
                break;
            }
        }
        match next {
            Some(v) => {
                vcol.push(v);
                if let Some(e2) = graph::some(assign[v]) {
                    ecol.push(e2);
                    via.push(v);
                    stack.push((e2, 0));
                }
            }
            None => {
                stack.pop();
                via.pop();
            }
        }
    }
    vcol.sort_unstable();
    ecol.sort_unstable();
    ecol.dedup();
    (false, vcol, ecol)
}

/// Chooses, for the differentiated equations `rows`, as many derivatives among `cand` as there
/// are rows, such that rows and chosen derivatives match; preferred first: a constant nonzero
/// coefficient, then no user-given start value on the variable, then the larger coefficient.
pub(super) fn select_dummies(
    rows: &[usize],
    cand: &[usize],
    residual: &[Expr],
    with_initial: &[bool],
    dae: &Dae,
) -> Option<Vec<(usize, String)>> {
    struct Scored {
        var: usize,
        constant: bool,
        free: bool,
        magnitude: f64,
        coefs: Vec<(usize, Expr)>,
    }
    // Each row differentiated for the candidates it mentions only: for every candidate and
    // every row it was quadratic in the set's size (a gear train of 1000 inertias: 0.9 s).
    let position: BTreeMap<usize, usize> = cand.iter().enumerate().map(|(i, &v)| (v, i)).collect();
    let mut coefs_of: Vec<Vec<(usize, Expr)>> = vec![Vec::new(); cand.len()];
    for &r in rows {
        let partials = sym::Derivatives::of(&residual[r]);
        for v in partials.vars() {
            let Some(&i) = position.get(&v) else { continue };
            let d = partials.wrt(Wrt::Var(v));
            if sym::as_num(&d) != Some(0.0) {
                coefs_of[i].push((r, d));
            }
        }
    }
    let mut scored: Vec<Scored> = cand
        .iter()
        .zip(coefs_of)
        .map(|(&v, coefs)| {
            let constant = !coefs.is_empty() && coefs.iter().all(|(_, d)| sym::as_num(d).is_some());
            let magnitude = coefs
                .iter()
                .filter_map(|(_, d)| sym::as_num(d))
                .fold(0.0f64, |a, b| a.max(b.abs()));
            let base = dae.variables[v].der_of.unwrap_or(v);
            Scored {
                var: v,
                constant,
                free: !with_initial.get(base).copied().unwrap_or(false),
                magnitude,
                coefs,
            }
        })
        .collect();
    scored.sort_by(|a, b| {
        b.constant
            .cmp(&a.constant)
            .then(b.free.cmp(&a.free))
            .then(b.magnitude.total_cmp(&a.magnitude))
            .then(a.var.cmp(&b.var))
    });
    // Greedy over the matroid of matchable column sets: keep a column when an augmenting path
    // from it reaches a free row.
    let row_pos: BTreeMap<usize, usize> = rows.iter().enumerate().map(|(i, &r)| (r, i)).collect();
    let col_rows: Vec<Vec<u32>> = scored
        .iter()
        .map(|s| {
            s.coefs
                .iter()
                .filter_map(|(r, _)| row_pos.get(r).map(|&i| i as u32))
                .collect()
        })
        .collect();
    let mut col_of_row = vec![graph::NONE; rows.len()];
    let mut row_of_col = vec![graph::NONE; scored.len()];
    let mut chosen = Vec::new();
    let mut visited = vec![graph::NONE; rows.len()];
    for c in 0..scored.len() {
        if chosen.len() == rows.len() {
            break;
        }
        if graph::augment(
            c,
            &col_rows,
            &mut col_of_row,
            &mut row_of_col,
            &mut visited,
            c as u32,
        ) {
            chosen.push(c);
        }
    }
    if chosen.len() < rows.len() {
        return None;
    }
    let name = |v: usize| dae.variables[v].name.clone();
    let mut is_chosen = vec![false; scored.len()];
    for &c in &chosen {
        is_chosen[c] = true;
    }
    // The columns each row has an entry in, in the order of `scored`.
    let mut cols_of_row: Vec<Vec<usize>> = vec![Vec::new(); rows.len()];
    for (c, rs) in col_rows.iter().enumerate() {
        for &i in rs {
            cols_of_row[i as usize].push(c);
        }
    }
    let mut out = Vec::new();
    for &c in &chosen {
        let s = &scored[c];
        let r = graph::some(row_of_col[c])
            .map(|i| rows[i])
            .unwrap_or(rows[0]);
        let coef = s
            .coefs
            .iter()
            .find(|(row, _)| *row == r)
            .map(|(_, d)| dae.show_short(d))
            .unwrap_or_default();
        let others: Vec<String> = row_pos
            .get(&r)
            .map_or(&[][..], |&i| &cols_of_row[i][..])
            .iter()
            .filter(|&&o| !is_chosen[o])
            .map(|&o| {
                let o = &scored[o];
                let d = o
                    .coefs
                    .iter()
                    .find(|(row, _)| *row == r)
                    .map(|(_, d)| dae.show_short(d))
                    .unwrap_or_default();
                format!("{} (coefficient {d})", name(o.var))
            })
            .collect();
        let mut reason = format!(
            "{} is solved from {} (coefficient {coef}{})",
            name(s.var),
            dae.describe_origin(&dae.equations[r].origin),
            if s.constant {
                ", a nonzero constant"
            } else {
                ""
            }
        );
        if !others.is_empty() {
            reason.push_str(&format!(
                "; kept as states: the variables behind {}",
                others.join(", ")
            ));
        }
        out.push((s.var, reason));
    }
    out.sort_by_key(|o| o.0);
    Some(out)
}
