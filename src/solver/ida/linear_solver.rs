//! faer's sparse LU behind SUNDIALS' linear-solver interface: the SUNLinearSolver that IDA's
//! sparse runs factor and solve with (`sparse.rs` is the factorization, safe code; this is the
//! C glue around it, part of the `ida` module that holds all of bondsim's `unsafe`).

use super::super::sparse::SparseLu;
use std::os::raw::{c_int, c_void};
use std::panic::{catch_unwind, AssertUnwindSafe};
use sundials_sys as sys;

/// faer's sparse LU behind SUNDIALS' linear-solver interface (content of the SUNLinearSolver).
struct FaerSolver {
    lu: SparseLu,
    n: usize,
    last_flag: i64,
}

/// A SUNLinearSolver whose setup refactors the sparse Jacobian with faer and whose solve uses
/// that factorization. Returns NULL when SUNDIALS cannot allocate it.
///
/// # Safety
/// `ctx` must be a valid SUNDIALS context; the returned solver must be freed with
/// `SUNLinSolFree` (its `free` op drops the Rust content) before the context.
pub(super) unsafe fn faer_linear_solver(
    ctx: sys::SUNContext,
    lu: SparseLu,
    n: usize,
) -> sys::SUNLinearSolver {
    let s = sys::SUNLinSolNewEmpty(ctx);
    if s.is_null() {
        return s;
    }
    let ops = &mut *(*s).ops;
    ops.gettype = Some(ls_gettype);
    ops.getid = Some(ls_getid);
    ops.setup = Some(ls_setup);
    ops.solve = Some(ls_solve);
    ops.lastflag = Some(ls_lastflag);
    ops.free = Some(ls_free);
    (*s).content = Box::into_raw(Box::new(FaerSolver {
        lu,
        n,
        last_flag: 0,
    })) as *mut c_void;
    s
}

unsafe extern "C" fn ls_gettype(_s: sys::SUNLinearSolver) -> sys::SUNLinearSolver_Type {
    sys::SUNLinearSolver_Type_SUNLINEARSOLVER_DIRECT
}

unsafe extern "C" fn ls_getid(_s: sys::SUNLinearSolver) -> sys::SUNLinearSolver_ID {
    sys::SUNLinearSolver_ID_SUNLINEARSOLVER_CUSTOM
}

unsafe extern "C" fn ls_lastflag(s: sys::SUNLinearSolver) -> i64 {
    // SAFETY: `s` is a solver made by faer_linear_solver, whose content is a FaerSolver.
    let content = (*s).content as *mut FaerSolver;
    if content.is_null() {
        0
    } else {
        (*content).last_flag
    }
}

unsafe extern "C" fn ls_setup(s: sys::SUNLinearSolver, a: sys::SUNMatrix) -> c_int {
    // SAFETY: `s` was made by faer_linear_solver; `a` is the CSC matrix IDA was given, whose
    // data holds the pattern's nnz values written by jacobian_sparse_cb.
    let solver = &mut *((*s).content as *mut FaerSolver);
    let nnz = solver.lu.nnz();
    let values = std::slice::from_raw_parts(sys::SUNSparseMatrix_Data(a), nnz);
    let ok = catch_unwind(AssertUnwindSafe(|| solver.lu.factor(values).is_ok())).unwrap_or(false);
    solver.last_flag = if ok {
        0
    } else {
        sys::SUNLS_PACKAGE_FAIL_REC as i64
    };
    // Positive: recoverable, IDA retries with a smaller step.
    if ok {
        0
    } else {
        sys::SUNLS_PACKAGE_FAIL_REC as c_int
    }
}

unsafe extern "C" fn ls_solve(
    s: sys::SUNLinearSolver,
    _a: sys::SUNMatrix,
    x: sys::N_Vector,
    b: sys::N_Vector,
    _tol: f64,
) -> c_int {
    // SAFETY: as in ls_setup; x and b are serial vectors of length n (possibly the same vector).
    let solver = &mut *((*s).content as *mut FaerSolver);
    let n = solver.n;
    let xp = sys::N_VGetArrayPointer(x);
    let bp = sys::N_VGetArrayPointer(b);
    if xp != bp {
        std::ptr::copy_nonoverlapping(bp, xp, n);
    }
    let xs = std::slice::from_raw_parts_mut(xp, n);
    let ok = catch_unwind(AssertUnwindSafe(|| solver.lu.solve(xs))).unwrap_or(false);
    solver.last_flag = if ok {
        0
    } else {
        sys::SUNLS_PACKAGE_FAIL_REC as i64
    };
    if ok {
        0
    } else {
        sys::SUNLS_PACKAGE_FAIL_REC as c_int
    }
}

unsafe extern "C" fn ls_free(s: sys::SUNLinearSolver) -> sys::SUNErrCode {
    // SAFETY: the content was made by Box::into_raw in faer_linear_solver and is freed once here;
    // SUNLinSolFreeEmpty then frees the ops table and the solver object.
    if s.is_null() {
        return 0;
    }
    if !(*s).content.is_null() {
        drop(Box::from_raw((*s).content as *mut FaerSolver));
        (*s).content = std::ptr::null_mut();
    }
    sys::SUNLinSolFreeEmpty(s);
    0
}
