//! Alias elimination and explicit substitution, the structure stage's first pass.
//!
//! Contract: [`eliminate_aliases`] removes `a = b` and `a = -b` with one of their variables;
//! [`eliminate_explicit`] then replaces each algebraic unknown that an equation defines outright
//! (once, with a constant coefficient) by that definition, every replacement resolved in terms
//! of the remaining variables, none longer than [`SUBSTITUTION_LIMIT`] nodes written out.
//! Deterministic: equations in order, candidates in variable order.

use super::*;

/// Alias elimination over the equations in order. Returns each variable's replacement and the
/// removed equations.
pub(super) fn eliminate_aliases(dae: &Dae, links: &Links) -> (Vec<Option<Expr>>, Vec<usize>) {
    let n = dae.variables.len();
    // Union-find with a sign: parent[k] = (sign, p) means x_k = sign * x_p.
    let mut parent: Vec<(f64, usize)> = (0..n).map(|k| (1.0, k)).collect();
    fn find(parent: &mut [(f64, usize)], k: usize) -> (f64, usize) {
        let (mut s, mut r) = parent[k];
        while parent[r].1 != r {
            s *= parent[r].0;
            r = parent[r].1;
        }
        parent[k] = (s, r);
        (s, r)
    }
    let mut removed = Vec::new();
    let mut used = vec![false; n];
    let mut merged: Vec<(usize, f64)> = Vec::new();
    for (e, eq) in dae.equations.iter().enumerate() {
        // Marked here, while the tree is in cache (a pass of its own re-read every tree).
        sym::visit_vars(&eq.residual, &mut |k| used[k] = true);
        let Some(c0) = sym::linear_form_into(&eq.residual, &mut merged) else {
            continue;
        };
        if c0 != 0.0 {
            continue;
        }
        // The coefficients per representative, in representative order, each summed in the
        // order its terms come (a stable sort, then runs added up: a node with thousands of
        // branches costs k log k, not k^2).
        for term in merged.iter_mut() {
            let (s, r) = find(&mut parent, term.0);
            *term = (r, term.1 * s);
        }
        merged.sort_by_key(|&(r, _)| r);
        merged.dedup_by(|later, kept| {
            let same = later.0 == kept.0;
            if same {
                kept.1 += later.1;
            }
            same
        });
        merged.retain(|&(_, c)| c != 0.0);
        let [(a, ca), (b, cb)] = merged[..] else {
            continue;
        };
        if ca.abs() != cb.abs() {
            continue;
        }
        if links.der_of(a).is_some() || links.der_of(b).is_some() {
            continue;
        }
        // b = s*a
        let s = -ca / cb;
        let (keep, drop) = match (links.der(a).is_some(), links.der(b).is_some()) {
            (false, true) => (b, a),
            _ => (a, b),
        };
        parent[drop] = (s, keep);
        if let (Some(dd), Some(dk)) = (links.der(drop), links.der(keep)) {
            parent[dd] = (s, dk);
        }
        removed.push(e);
    }
    let alias = (0..n)
        .map(|k| {
            let (s, r) = find(&mut parent, k);
            if !used[k] && links.der_of(k).is_none() && links.der(k).is_none() {
                // In no equation at all (a node no port uses): nothing to solve for.
                Some(sym::num(0.0))
            } else if r == k {
                None
            } else if s == 1.0 {
                Some(Expr::Var(r))
            } else {
                Some(sym::neg(Expr::Var(r)))
            }
        })
        .collect();
    (alias, removed)
}

/// Expressions larger than this are not substituted (the residual would grow without bound).
pub(super) const SUBSTITUTION_LIMIT: usize = 120;

pub(super) fn expr_size(e: &Expr) -> usize {
    match e {
        Expr::Neg(a) => 1 + expr_size(a),
        Expr::Bin(_, ab) => {
            let [a, b] = &**ab;
            1 + expr_size(a) + expr_size(b)
        }
        Expr::Call(_, args) => 1 + args.iter().map(expr_size).sum::<usize>(),
        // Substituted, a shared subtree stays shared: it does not grow the residual.
        _ => 1,
    }
}

/// Explicit substitution ("tearing" of the trivial kind): an equation in which a component's
/// algebraic unknown appears exactly once, with a constant nonzero coefficient, defines it
/// (`damper.f = c*(v(a) - v(b))`, `cutter.f = m*der(v(cut))`); the unknown is replaced by that
/// expression everywhere and the equation removed. Node potentials and variables that appear
/// differentiated are kept, and so are the sources' equations (the inputs). Deterministic:
/// equations in order, candidates in variable order.
pub(super) fn eliminate_explicit(
    dae: &Dae,
    sources: &[bool],
    definable: &[bool],
    alias: &mut [Option<Expr>],
    removed: &mut Vec<usize>,
) -> Vec<bool> {
    let mut is_removed = vec![false; dae.equations.len()];
    // The equation that defines each variable replaced here (usize::MAX: none).
    let mut defined_by = vec![usize::MAX; alias.len()];
    for &e in removed.iter() {
        is_removed[e] = true;
    }
    // Replacements may mention variables eliminated later; `resolve` follows them (memoized by
    // writing the resolved form back). A replacement already resolved (no replaced variable in
    // it, and in the constructors' form) would be rebuilt unchanged: it is copied as it is.
    fn resolve(e: &Expr, alias: &mut [Option<Expr>], depth: usize) -> Expr {
        sym::map_vars(e, &mut |k| {
            let Some(a) = &alias[k] else {
                return Expr::Var(k);
            };
            if depth >= 64 || is_resolved(a, alias) {
                return a.clone();
            }
            let a = a.clone();
            let r = resolve(&a, alias, depth + 1);
            alias[k] = Some(r.clone());
            r
        })
    }
    fn is_resolved(e: &Expr, alias: &[Option<Expr>]) -> bool {
        let mut clean = true;
        sym::visit_vars(e, &mut |k| clean &= alias[k].is_none());
        clean && sym::is_simplified(e)
    }
    // Per variable, read once in order rather than per mention: whether it may be defined by an
    // equation (`definable`, a component's algebraic unknown), and whether it has a replacement
    // yet (kept with `alias`, and returned). At 10^5 masses, looking these up in the variables
    // and the replacements themselves was a cache miss per mention.
    let mut has_alias: Vec<bool> = alias.iter().map(Option::is_some).collect();
    let mut mentioned = Vec::new();
    for (e, eq) in dae.equations.iter().enumerate() {
        if is_removed[e] {
            continue;
        }
        // A source's equation is the model's input: it stays, so that it can be driven
        // (frequency responses) and read.
        if matches!(eq.origin, EqOrigin::Component { comp, .. } if sources.get(comp).copied().unwrap_or(false))
        {
            continue;
        }
        // Resolved only when it mentions an eliminated variable (a copy of every residual was
        // most of this pass at 10^5 masses).
        let mut aliased = false;
        mentioned.clear();
        sym::visit_vars(&eq.residual, &mut |k| {
            aliased |= has_alias[k];
            mentioned.push(k);
        });
        let resolved;
        let res = if aliased {
            resolved = resolve(&eq.residual, alias, 0);
            mentioned.clear();
            sym::visit_vars(&resolved, &mut |k| mentioned.push(k));
            &resolved
        } else {
            &eq.residual
        };
        // Each variable with the number of times it appears, in variable order.
        mentioned.sort_unstable();
        let counts = mentioned
            .chunk_by(|a, b| a == b)
            .map(|run| (run[0], run.len()));
        let candidate = counts.into_iter().find_map(|(k, c)| {
            let eligible = c == 1 && !has_alias[k] && definable[k];
            if !eligible {
                return None;
            }
            let coef = sym::as_num(&sym::diff(res, Wrt::Var(k)))?;
            (coef != 0.0 && coef.is_finite()).then_some((k, coef))
        });
        let Some((x, coef)) = candidate else { continue };
        // res = coef*x + rest  =>  x = -rest/coef
        let rest = sym::map_vars(res, &mut |k| {
            if k == x {
                sym::num(0.0)
            } else {
                Expr::Var(k)
            }
        });
        let replacement = sym::div(sym::neg(rest), sym::num(coef));
        if expr_size(&replacement) > SUBSTITUTION_LIMIT {
            continue;
        }
        alias[x] = Some(replacement);
        has_alias[x] = true;
        is_removed[e] = true;
        defined_by[x] = e;
        removed.push(e);
    }
    let kept = resolve_all(alias, &defined_by);
    if !kept.is_empty() {
        for &x in &kept {
            has_alias[x] = false;
            is_removed[defined_by[x]] = false;
        }
        removed.retain(|&e| is_removed[e]);
    }
    removed.sort_unstable();
    has_alias
}

/// Every replacement in terms of the remaining variables only, each resolved once, after the
/// replacements it mentions: depth first, on an explicit stack. They form a DAG (a replacement
/// mentions only variables not replaced when it was made; one seen again while open is left
/// as it is). A replacement whose resolved form would be longer than [`SUBSTITUTION_LIMIT`]
/// written out is undone: its variable stays an unknown with the equation that defined it
/// (`defined_by`), and the variables it returns are those. A gear train's torques, each in
/// terms of the next, resolved to chains as long as the train (quadratic: 2000 inertias took
/// 2.1 s and 850 MB), and as one dense residual they made the Jacobian quadratic too; cut
/// into pieces of the limit's length the system stays sparse.
fn resolve_all(alias: &mut [Option<Expr>], defined_by: &[usize]) -> Vec<usize> {
    let mut kept = Vec::new();
    const NEW: u8 = 0;
    const OPEN: u8 = 1;
    const RESOLVED: u8 = 2;
    let mut state = vec![NEW; alias.len()];
    let mut stack = Vec::new();
    for root in 0..alias.len() {
        if alias[root].is_none() || state[root] == RESOLVED {
            continue;
        }
        stack.push(root);
        while let Some(&k) = stack.last() {
            state[k] = OPEN;
            let Some(a) = &alias[k] else {
                stack.pop();
                continue;
            };
            let (mut next, mut replaced) = (None, false);
            sym::visit_vars(a, &mut |j| {
                if alias[j].is_some() {
                    replaced = true;
                    if state[j] == NEW && next.is_none() {
                        next = Some(j);
                    }
                }
            });
            if let Some(j) = next {
                stack.push(j);
                continue;
            }
            stack.pop();
            state[k] = RESOLVED;
            // One that mentions no replaced variable is final as it is (in the constructors'
            // form already).
            if !replaced {
                continue;
            }
            let a = alias[k].take().unwrap_or_else(|| sym::num(0.0));
            let r = sym::simplify(&sym::map_vars(&a, &mut |j| match (&alias[j], state[j]) {
                (Some(b), RESOLVED) => b.clone(),
                _ => Expr::Var(j),
            }));
            let undo = defined_by[k] != usize::MAX
                && sym::written_size_up_to(&r, SUBSTITUTION_LIMIT + 1) > SUBSTITUTION_LIMIT;
            if undo {
                kept.push(k);
            } else {
                alias[k] = Some(r);
            }
        }
    }
    kept
}
