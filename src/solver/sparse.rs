//! faer's sparse LU as IDA's linear solver: the symbolic factorization (fill-reducing ordering)
//! is computed once from the Jacobian's pattern; every IDA setup refactors the values only.
//!
//! Contract: safe code only (the C glue lives in `ida.rs`). A numerically singular matrix is
//! reported as `Err`/`false` (IDA treats it as recoverable and cuts the step); faer reports only
//! structural singularity itself, so solutions are checked for non-finite entries.

use faer::dyn_stack::{MemBuffer, MemStack, StackReq};
use faer::sparse::linalg::lu::{factorize_symbolic_lu, LuRef, NumericLu, SymbolicLu};
use faer::sparse::{SparseColMatRef, SymbolicSparseColMatRef};
use faer::{Conj, MatMut, Par};

pub struct SparseLu {
    n: usize,
    col_ptr: Vec<usize>,
    row_idx: Vec<usize>,
    symbolic: SymbolicLu<usize>,
    numeric: NumericLu<usize, f64>,
    scratch: MemBuffer,
    factored: bool,
}

impl SparseLu {
    /// The symbolic factorization of an n x n pattern in CSC form (rows sorted in each column).
    pub fn new(n: usize, col_ptr: Vec<usize>, row_idx: Vec<usize>) -> Result<SparseLu, String> {
        let pattern = SymbolicSparseColMatRef::new_checked(n, n, &col_ptr, None, &row_idx);
        let symbolic = factorize_symbolic_lu(pattern, Default::default()).map_err(|e| {
            format!("the sparse LU could not analyse the Jacobian's pattern: {e:?}")
        })?;
        let req = StackReq::any_of(&[
            symbolic.factorize_numeric_lu_scratch::<f64>(Par::Seq, Default::default()),
            symbolic.solve_in_place_scratch::<f64>(1, Par::Seq),
        ]);
        Ok(SparseLu {
            n,
            col_ptr,
            row_idx,
            symbolic,
            numeric: NumericLu::new(),
            scratch: MemBuffer::new(req),
            factored: false,
        })
    }

    pub fn nnz(&self) -> usize {
        self.row_idx.len()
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
        self.symbolic
            .factorize_numeric_lu(
                &mut self.numeric,
                a,
                Par::Seq,
                MemStack::new(&mut self.scratch),
                Default::default(),
            )
            .map_err(|e| format!("the sparse LU failed: {e:?}"))?;
        self.factored = true;
        Ok(())
    }

    /// Solves in place; false when not factored or the solution is not finite (a singular pivot).
    pub fn solve(&mut self, rhs: &mut [f64]) -> bool {
        if !self.factored || rhs.len() != self.n {
            return false;
        }
        let lu = LuRef::new_unchecked(&self.symbolic, &self.numeric);
        let m = MatMut::from_column_major_slice_mut(rhs, self.n, 1);
        lu.solve_in_place_with_conj(Conj::No, m, Par::Seq, MemStack::new(&mut self.scratch));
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
