//! faer's sparse LU as IDA's linear solver: the fill-reducing column ordering (COLAMD) is
//! computed once from the Jacobian's pattern; every IDA setup refactors the values only.
//!
//! The factorization is faer's simplicial (left-looking, partial pivoting) LU, the method of
//! KLU and of circuit simulators: network Jacobians have a few entries a column and almost no
//! fill, so supernodes do not pay. The triangular solves are our own loops over faer's
//! factors, with the pivots inverted once per factorization: in a chain each column's
//! unknown waits on the previous one, and a division in that chain was most of the solve.
//!
//! Contract: safe code only (the C glue lives in `ida/linear_solver.rs`). A numerically singular matrix is
//! reported as `Err`/`false` (IDA treats it as recoverable and cuts the step): a zero or
//! non-finite pivot fails the factorization, and solutions are checked for non-finite entries.

use faer::dyn_stack::{MemBuffer, MemStack, StackReq};
use faer::perm::PermRef;
use faer::sparse::linalg::colamd;
use faer::sparse::linalg::lu::simplicial::{
    factorize_simplicial_numeric_lu, factorize_simplicial_numeric_lu_scratch, SimplicialLu,
};
use faer::sparse::{SparseColMatRef, SymbolicSparseColMatRef};

/// COLAMD's fill-reducing column permutation of an n x n pattern, and its inverse.
fn column_ordering<I: faer::Index>(
    n: usize,
    col_ptr: &[I],
    row_idx: &[I],
) -> Result<(Vec<I>, Vec<I>), String> {
    let fail = |e: &dyn std::fmt::Debug| {
        format!("the sparse LU could not order the Jacobian's columns: {e:?}")
    };
    let pattern = SymbolicSparseColMatRef::new_checked(n, n, col_ptr, None, row_idx);
    let (mut perm, mut perm_inv) = (vec![I::truncate(0); n], vec![I::truncate(0); n]);
    let mut scratch = MemBuffer::try_new(colamd::order_scratch::<I>(n, n, row_idx.len()))
        .map_err(|e| fail(&e))?;
    colamd::order(
        &mut perm,
        &mut perm_inv,
        pattern,
        Default::default(),
        MemStack::new(&mut scratch),
    )
    .map_err(|e| fail(&e))?;
    Ok((perm, perm_inv))
}

pub struct SparseLu {
    n: usize,
    col_ptr: Vec<usize>,
    row_idx: Vec<usize>,
    col_perm: Vec<usize>,
    col_perm_inv: Vec<usize>,
    row_perm: Vec<usize>,
    row_perm_inv: Vec<usize>,
    lu: SimplicialLu<usize, f64>,
    inverse_pivots: Vec<f64>,
    work: Vec<f64>,
    scratch: MemBuffer,
    factored: bool,
}

impl SparseLu {
    /// The column ordering of an n x n pattern in CSC form (rows sorted in each column).
    pub fn new(n: usize, col_ptr: Vec<usize>, row_idx: Vec<usize>) -> Result<SparseLu, String> {
        // Ordered with 32-bit indices when they fit: COLAMD's workspace is a few integers per
        // nonzero, and at 10^5 masses the 64-bit one was 31 MB of fresh memory.
        let (col_perm, col_perm_inv) = if row_idx.len() < u32::MAX as usize && n < u32::MAX as usize
        {
            let narrow = |v: &[usize]| v.iter().map(|&x| x as u32).collect::<Vec<u32>>();
            let (cp, ri) = (narrow(&col_ptr), narrow(&row_idx));
            let (perm, perm_inv) = column_ordering::<u32>(n, &cp, &ri)?;
            let widen = |v: Vec<u32>| v.into_iter().map(|x| x as usize).collect::<Vec<usize>>();
            (widen(perm), widen(perm_inv))
        } else {
            column_ordering::<usize>(n, &col_ptr, &row_idx)?
        };
        let req = StackReq::any_of(&[factorize_simplicial_numeric_lu_scratch::<usize, f64>(n, n)]);
        Ok(SparseLu {
            n,
            col_ptr,
            row_idx,
            col_perm,
            col_perm_inv,
            row_perm: vec![0; n],
            row_perm_inv: vec![0; n],
            lu: SimplicialLu::new(),
            inverse_pivots: vec![0.0; n],
            work: vec![0.0; n],
            scratch: MemBuffer::new(req),
            factored: false,
        })
    }

    pub fn nnz(&self) -> usize {
        self.row_idx.len()
    }
    pub fn size(&self) -> usize {
        self.n
    }
    pub fn is_factored(&self) -> bool {
        self.factored
    }
    pub fn invalidate(&mut self) {
        self.factored = false;
    }
    /// The smallest and largest |pivot| of the last factorization ((inf, 0) when none).
    pub fn pivot_range(&self) -> (f64, f64) {
        if !self.factored {
            return (f64::INFINITY, 0.0);
        }
        self.inverse_pivots
            .iter()
            .fold((f64::INFINITY, 0.0f64), |(lo, hi), &ip| {
                let u = 1.0 / ip.abs();
                (lo.min(u), hi.max(u))
            })
    }

    /// Refactors with new values (in the pattern's CSC order).
    pub fn factor(&mut self, values: &[f64]) -> Result<(), String> {
        self.factored = false;
        if values.len() != self.row_idx.len() || values.iter().any(|v| !v.is_finite()) {
            return Err("the Jacobian has non-finite entries".into());
        }
        let pattern = SymbolicSparseColMatRef::new_checked(
            self.n,
            self.n,
            &self.col_ptr,
            None,
            &self.row_idx,
        );
        let a = SparseColMatRef::new(pattern, values);
        factorize_simplicial_numeric_lu(
            &mut self.row_perm,
            &mut self.row_perm_inv,
            &mut self.lu,
            a,
            PermRef::new_checked(&self.col_perm, &self.col_perm_inv, self.n),
            MemStack::new(&mut self.scratch),
        )
        .map_err(|e| format!("the sparse LU failed: {e:?}"))?;
        // U keeps each column's pivot as its last entry.
        let u = self.lu.u_factor_unsorted();
        let (ptr, rows, vals) = (u.col_ptr(), u.row_idx(), u.val());
        for j in 0..self.n {
            let last = ptr[j + 1]
                .checked_sub(1)
                .filter(|&p| p >= ptr[j] && rows[p] == j);
            let pivot = last.map_or(0.0, |p| vals[p]);
            if pivot == 0.0 || !pivot.is_finite() {
                return Err(format!("the sparse LU met a zero pivot in column {j}"));
            }
            self.inverse_pivots[j] = 1.0 / pivot;
        }
        self.factored = true;
        Ok(())
    }

    /// Solves in place; false when not factored or the solution is not finite.
    pub fn solve(&mut self, rhs: &mut [f64]) -> bool {
        if !self.factored || rhs.len() != self.n {
            return false;
        }
        let x = &mut self.work;
        for (xi, &r) in x.iter_mut().zip(&self.row_perm) {
            *xi = rhs[r];
        }
        // L: unit diagonal, stored first in each column.
        let l = self.lu.l_factor_unsorted();
        let (ptr, rows, vals) = (l.col_ptr(), l.row_idx(), l.val());
        for j in 0..self.n {
            let xj = x[j];
            if xj != 0.0 {
                for p in ptr[j] + 1..ptr[j + 1] {
                    x[rows[p]] -= vals[p] * xj;
                }
            }
        }
        // U: the pivot stored last in each column.
        let u = self.lu.u_factor_unsorted();
        let (ptr, rows, vals) = (u.col_ptr(), u.row_idx(), u.val());
        for j in (0..self.n).rev() {
            let xj = x[j] * self.inverse_pivots[j];
            x[j] = xj;
            if xj != 0.0 {
                for p in ptr[j]..ptr[j + 1] - 1 {
                    x[rows[p]] -= vals[p] * xj;
                }
            }
        }
        for (r, &k) in rhs.iter_mut().zip(&self.col_perm_inv) {
            *r = x[k];
        }
        rhs.iter().all(|x| x.is_finite())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn solves_a_tridiagonal_system_and_reports_a_singular_one() {
        // -x(i-1) + 4 x(i) - x(i+1) = b, n = 50, columns sorted.
        let n: usize = 50;
        let (mut cp, mut ri, mut vals) = (vec![0], Vec::new(), Vec::new());
        for j in 0..n {
            for i in j.saturating_sub(1)..(j + 2).min(n) {
                ri.push(i);
                vals.push(if i == j { 4.0 } else { -1.0 });
            }
            cp.push(ri.len());
        }
        let mut lu = SparseLu::new(n, cp.clone(), ri.clone()).unwrap();
        lu.factor(&vals).unwrap();
        let x: Vec<f64> = (0..n).map(|i| (i as f64).sin()).collect();
        let mut b = vec![0.0; n];
        for j in 0..n {
            for k in cp[j]..cp[j + 1] {
                b[ri[k]] += vals[k] * x[j];
            }
        }
        assert!(lu.solve(&mut b));
        for i in 0..n {
            assert!((b[i] - x[i]).abs() < 1e-12);
        }
        // The same pattern with all values zero: singular, reported, not a panic.
        let zeros = vec![0.0; vals.len()];
        let ok = lu.factor(&zeros).is_ok() && {
            let mut r = vec![1.0; n];
            lu.solve(&mut r)
        };
        assert!(!ok);
    }
}
