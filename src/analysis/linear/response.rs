//! Frequency responses at an operating point: `(F_y + jw F_y') Y = e` solved for a unit change
//! of a source's value, one solve a frequency, no time simulation.
//!
//! Contract: dense complex LU below [`SPARSE_RESPONSE_FROM`] unknowns, from there one sparse LU
//! a frequency of the equivalent real system of twice the size; the tests compare the two.

use super::{compiled_at, dense_parts, gradient, OperatingPoint};
use crate::analysis::Prepared;
use crate::equations::tape::Slot;
use crate::equations::EqOrigin;
use faer::c64;
use faer::linalg::solvers::Solve;

/// From this many unknowns a frequency response solves each frequency with one sparse LU (of
/// the real 2n x 2n form of `F_y + jw F_y'`), below it with a dense complex one.
pub const SPARSE_RESPONSE_FROM: usize = 200;

/// One point of a frequency response: the output's complex amplitude per unit input.
#[derive(Clone, Debug, serde::Serialize)]
pub struct ResponsePoint {
    pub hz: f64,
    pub re: f64,
    pub im: f64,
    pub magnitude: f64,
    pub phase_deg: f64,
}

/// The response of `output` (a `comp.var`) to a unit change of the value of the source
/// component `source`, at each frequency (Hz).
pub fn frequency_response(
    p: &Prepared,
    op: &OperatingPoint,
    source: &str,
    output: &str,
    hz: &[f64],
) -> Result<Vec<ResponsePoint>, String> {
    frequency_response_with(p, op, source, output, hz, None)
}

/// [`frequency_response`], `sparse` choosing the solver (None: by size; the tests compare).
pub fn frequency_response_with(
    p: &Prepared,
    op: &OperatingPoint,
    source: &str,
    output: &str,
    hz: &[f64],
    sparse: Option<bool>,
) -> Result<Vec<ResponsePoint>, String> {
    let (ci, c) = p
        .model
        .component(source)
        .ok_or_else(|| format!("no component `{source}`"))?;
    if !c.kind.is_source() {
        return Err(format!("`{source}` ({}) is not a source", c.kind.type_name));
    }
    let r = &p.reduced;
    // The source's own equation `value(source) = u`: its residual moves by -du.
    let row = r
        .equations
        .iter()
        .position(|&e| matches!(r.dae.equations[e].origin, EqOrigin::Component { comp, .. } if comp == ci))
        .ok_or_else(|| format!("`{source}`'s equation was eliminated; it cannot be driven"))?;
    let n = r.y_vars.len();
    let sparse = sparse.unwrap_or(n >= SPARSE_RESPONSE_FROM);
    // The output as a linear combination of y and y' entries, from its gradient.
    let e = p.expr_of(output)?;
    let grad = gradient(p, op, &e)?;
    let solutions = if sparse {
        sparse_solutions(p, op, row, hz)?
    } else {
        dense_solutions(p, op, row, hz)?
    };
    let mut out = Vec::new();
    for (&f, x) in hz.iter().zip(&solutions) {
        let w = 2.0 * std::f64::consts::PI * f;
        let mut h = c64::new(0.0, 0.0);
        for (slot, g) in &grad {
            match slot {
                Slot::Y(i) => h += x[*i] * *g,
                Slot::Yp(i) => h += x[*i] * c64::new(0.0, w) * *g,
                Slot::Const(_) => {}
            }
        }
        out.push(ResponsePoint {
            hz: f,
            re: h.re,
            im: h.im,
            magnitude: h.norm(),
            phase_deg: h.arg().to_degrees(),
        });
    }
    Ok(out)
}

/// `(F_y + jw F_y') x = e_row` at each frequency, by dense complex LU.
fn dense_solutions(
    p: &Prepared,
    op: &OperatingPoint,
    row: usize,
    hz: &[f64],
) -> Result<Vec<Vec<c64>>, String> {
    let (n, dy, dyp) = dense_parts(p, op)?;
    Ok(hz
        .iter()
        .map(|&f| {
            let w = 2.0 * std::f64::consts::PI * f;
            let a =
                faer::Mat::<c64>::from_fn(n, n, |i, j| c64::new(dy[j * n + i], w * dyp[j * n + i]));
            let mut rhs = faer::Mat::<c64>::from_fn(n, 1, |i, _| {
                c64::new(if i == row { 1.0 } else { 0.0 }, 0.0)
            });
            a.partial_piv_lu().solve_in_place(&mut rhs);
            (0..n).map(|i| rhs[(i, 0)]).collect()
        })
        .collect())
}

/// The same by one sparse LU a frequency of the real form `[[A, -wB], [wB, A]] [xr; xi] =
/// [e; 0]` (A = F_y, B = F_y'): the pattern, and so its fill-reducing ordering, is the same at
/// every frequency, and the network's few entries a column stay few.
fn sparse_solutions(
    p: &Prepared,
    op: &OperatingPoint,
    row: usize,
    hz: &[f64],
) -> Result<Vec<Vec<c64>>, String> {
    let r = &p.reduced;
    let n = r.y_vars.len();
    let mut sys = compiled_at(p, op)?;
    let entries = sys.jacobian_entries(op.t, &op.y, &op.yp);
    // Per column of the 2n form, its entries: (row, which value) with the value's kind
    // 0: a, 1: -w*b, 2: +w*b; columns 0..n take [A; wB], columns n..2n take [-wB; A].
    let mut columns: Vec<Vec<(usize, u8, usize)>> = vec![Vec::new(); 2 * n];
    for (k, &(i, j, _, _)) in entries.iter().enumerate() {
        columns[j].push((i, 0, k));
        columns[j].push((n + i, 2, k));
        columns[n + j].push((i, 1, k));
        columns[n + j].push((n + i, 0, k));
    }
    let mut col_ptr = vec![0usize];
    let mut row_idx = Vec::new();
    let mut source = Vec::new();
    for c in &mut columns {
        c.sort_unstable_by_key(|e| e.0);
        for &(i, kind, k) in c.iter() {
            row_idx.push(i);
            source.push((kind, k));
        }
        col_ptr.push(row_idx.len());
    }
    let mut lu = crate::solver::sparse::SparseLu::new(2 * n, col_ptr, row_idx)?;
    let mut values = vec![0.0; source.len()];
    let mut out = Vec::with_capacity(hz.len());
    for &f in hz {
        let w = 2.0 * std::f64::consts::PI * f;
        for (v, &(kind, k)) in values.iter_mut().zip(&source) {
            let (_, _, a, b) = entries[k];
            *v = match kind {
                0 => a,
                1 => -w * b,
                _ => w * b,
            };
        }
        lu.factor(&values)
            .map_err(|e| format!("the linearized model is singular at {f} Hz: {e}"))?;
        let mut x = vec![0.0; 2 * n];
        x[row] = 1.0;
        if !lu.solve(&mut x) {
            return Err(format!("the linearized model is singular at {f} Hz"));
        }
        out.push((0..n).map(|i| c64::new(x[i], x[n + i])).collect());
    }
    Ok(out)
}
