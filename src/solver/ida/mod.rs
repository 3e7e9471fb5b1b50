//! The unsafe boundary around SUNDIALS IDA (sundials-sys, vendored and statically linked).

use super::sparse::SparseLu;
use super::{Dae, Options, Recoverable};
use linear_solver::faer_linear_solver;
use std::any::Any;
use std::os::raw::{c_int, c_long, c_void};
use std::panic::{catch_unwind, resume_unwind, AssertUnwindSafe};
use sundials_sys as sys;

mod linear_solver;

/// Why IDA stopped.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum IdaError {
    #[error("IDA could not be set up: {0}")]
    Setup(String),
    #[error("IDA failed at t = {t:.6e} s (last step {h:.3e} s): {flag}: {meaning}")]
    Failed {
        flag: String,
        meaning: &'static str,
        t: f64,
        h: f64,
    },
    #[error("IDA could not find consistent initial values: {flag}: {meaning}")]
    InitialConditions { flag: String, meaning: &'static str },
}

impl IdaError {
    /// A run stopped at `t` by bondsim rather than by IDA (an interrupt, chattering, too much
    /// work): no step was being taken.
    pub fn stopped(flag: &str, meaning: &'static str, t: f64) -> IdaError {
        IdaError::Failed {
            flag: flag.into(),
            meaning,
            t,
            h: 0.0,
        }
    }
}

/// Solver statistics.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize)]
pub struct Stats {
    pub steps: i64,
    pub residual_evals: i64,
    pub jacobian_evals: i64,
    pub nonlinear_iters: i64,
    pub error_test_fails: i64,
    pub nonlinear_conv_fails: i64,
    pub linear_setups: i64,
}

/// Subnormal numbers (a far end of a long chain decaying towards 1e-320) make every vector
/// operation several times slower on x86; IDA's accuracy never depends on them. While the guard
/// lives, the floating-point unit flushes them to zero; the previous mode comes back on drop.
struct FlushSubnormals {
    #[cfg(target_arch = "x86_64")]
    saved: u32,
}

impl FlushSubnormals {
    fn new() -> FlushSubnormals {
        #[cfg(target_arch = "x86_64")]
        {
            let mut saved: u32 = 0;
            // SAFETY: stmxcsr/ldmxcsr read and write this thread's SSE control register; setting
            // FTZ (bit 15) and DAZ (bit 6) changes only how subnormals are rounded.
            unsafe {
                std::arch::asm!("stmxcsr [{}]", in(reg) &mut saved, options(nostack));
                let flushed = saved | (1 << 15) | (1 << 6);
                std::arch::asm!("ldmxcsr [{}]", in(reg) &flushed, options(nostack));
            }
            FlushSubnormals { saved }
        }
        #[cfg(not(target_arch = "x86_64"))]
        FlushSubnormals {}
    }
}

impl Drop for FlushSubnormals {
    fn drop(&mut self) {
        #[cfg(target_arch = "x86_64")]
        // SAFETY: restores the value read in `new` on the same thread.
        unsafe {
            std::arch::asm!("ldmxcsr [{}]", in(reg) &self.saved, options(nostack));
        }
    }
}

/// Where a call to [`Ida::solve_until`] stopped.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Reached {
    pub t: f64,
    /// True when an event function crossed zero at `t`.
    pub root: bool,
}

impl Stats {
    /// The sum of two runs' counts (IDAReInit restarts IDA's counters).
    pub fn plus(&self, o: &Stats) -> Stats {
        Stats {
            steps: self.steps + o.steps,
            residual_evals: self.residual_evals + o.residual_evals,
            jacobian_evals: self.jacobian_evals + o.jacobian_evals,
            nonlinear_iters: self.nonlinear_iters + o.nonlinear_iters,
            error_test_fails: self.error_test_fails + o.error_test_fails,
            nonlinear_conv_fails: self.nonlinear_conv_fails + o.nonlinear_conv_fails,
            linear_setups: self.linear_setups + o.linear_setups,
        }
    }
}

struct Callback<S: Dae> {
    system: S,
    n: usize,
    panic: Option<Box<dyn Any + Send>>,
    /// rtol, atol and the fixed scales of the error weights (see `Options::scale`).
    rtol: f64,
    atol: Vec<f64>,
    scale: Vec<Option<f64>>,
    /// See `Options::scale_group`; and each group's largest |y|, a buffer.
    scale_group: Vec<Option<u32>>,
    group_size: Vec<f64>,
    /// The sparse Jacobian's pattern (SUNDIALS index type) and a buffer for its values.
    csc: Option<Csc>,
}

struct Csc {
    col_ptr: Vec<i64>,
    row_idx: Vec<i64>,
    values: Vec<f64>,
}

#[allow(clippy::too_many_arguments)]
extern "C" fn jacobian_sparse_cb<S: Dae>(
    t: f64,
    cj: f64,
    y: sys::N_Vector,
    yp: sys::N_Vector,
    _r: sys::N_Vector,
    jac: sys::SUNMatrix,
    data: *mut c_void,
    _t1: sys::N_Vector,
    _t2: sys::N_Vector,
    _t3: sys::N_Vector,
) -> c_int {
    // SAFETY: as in residual_cb; `jac` is the CSC matrix created with room for the pattern's nnz
    // entries and n + 1 column pointers. SUNMatZero clears its structure, so the whole pattern
    // is written on every call.
    let cb = unsafe { &mut *(data as *mut Callback<S>) };
    let n = cb.n;
    let Some(csc) = cb.csc.as_mut() else {
        return -1;
    };
    let nnz = csc.row_idx.len();
    let (y, yp) = unsafe {
        (
            std::slice::from_raw_parts(sys::N_VGetArrayPointer(y), n),
            std::slice::from_raw_parts(sys::N_VGetArrayPointer(yp), n),
        )
    };
    let system = &mut cb.system;
    let values = &mut csc.values;
    match catch_unwind(AssertUnwindSafe(|| {
        system.jacobian_csc(t, cj, y, yp, values)
    })) {
        Ok(Ok(())) => {}
        Ok(Err(Recoverable)) => return 1,
        Err(payload) => {
            cb.panic = Some(payload);
            return -1;
        }
    }
    unsafe {
        std::slice::from_raw_parts_mut(sys::SUNSparseMatrix_IndexPointers(jac), n + 1)
            .copy_from_slice(&csc.col_ptr);
        std::slice::from_raw_parts_mut(sys::SUNSparseMatrix_IndexValues(jac), nnz)
            .copy_from_slice(&csc.row_idx);
        std::slice::from_raw_parts_mut(sys::SUNSparseMatrix_Data(jac), nnz)
            .copy_from_slice(&csc.values);
    }
    if csc.values.iter().all(|v| v.is_finite()) {
        0
    } else {
        1
    }
}

extern "C" fn weights_cb<S: Dae>(y: sys::N_Vector, ewt: sys::N_Vector, data: *mut c_void) -> c_int {
    // SAFETY: as in residual_cb; `y` and `ewt` are serial vectors of length n.
    let cb = unsafe { &mut *(data as *mut Callback<S>) };
    let n = cb.n;
    let (y, w) = unsafe {
        (
            std::slice::from_raw_parts(sys::N_VGetArrayPointer(y), n),
            std::slice::from_raw_parts_mut(sys::N_VGetArrayPointer(ewt), n),
        )
    };
    if !cb.group_size.is_empty() {
        cb.group_size.fill(0.0);
        for (i, g) in cb.scale_group.iter().enumerate() {
            if let Some(g) = g {
                let s = &mut cb.group_size[*g as usize];
                *s = s.max(y[i].abs());
            }
        }
    }
    for i in 0..n {
        let own = cb.scale[i].unwrap_or(y[i].abs());
        let size = match cb.scale_group[i] {
            Some(g) => own.max(cb.group_size[g as usize]),
            None => own,
        };
        let d = cb.rtol * size + cb.atol[i];
        if d.is_nan() || d <= 0.0 {
            return -1;
        }
        w[i] = 1.0 / d;
    }
    0
}

/// An IDA integrator over a dense matrix with SUNDIALS' dense LU.
pub struct Ida<S: Dae> {
    ctx: sys::SUNContext,
    mem: *mut c_void,
    y: sys::N_Vector,
    yp: sys::N_Vector,
    mat: sys::SUNMatrix,
    ls: sys::SUNLinearSolver,
    callback: Box<Callback<S>>,
    n: usize,
    /// IDA's internal time when the last call returned the end of a step (every root up to it
    /// located and returned); None after a root return, a restart or a failure. A landing at
    /// or before it is interpolated without calling IDA (see [`Ida::solve_until`]).
    step_end: Option<f64>,
    /// A root IDA returned beyond the landing asked for, to be returned once a landing reaches
    /// it (IDA's state and root information are still those of that root).
    pending_root: Option<f64>,
    /// At most this many steps between two landings (`Options::max_steps`).
    max_steps: i64,
}

fn meaning(flag: c_int) -> &'static str {
    match flag {
        sys::IDA_TOO_MUCH_WORK => "too many steps before reaching the output time",
        sys::IDA_TOO_MUCH_ACC => {
            "the tolerances asked for more accuracy than the arithmetic allows"
        }
        sys::IDA_ERR_FAIL => "the error test failed repeatedly (a discontinuity or a singularity)",
        sys::IDA_CONV_FAIL => "the Newton iteration failed repeatedly to converge",
        sys::IDA_LINIT_FAIL | sys::IDA_LSETUP_FAIL => {
            "the Jacobian could not be factored (singular)"
        }
        sys::IDA_LSOLVE_FAIL => "the linear solve failed",
        sys::IDA_RES_FAIL => "the residual failed unrecoverably",
        sys::IDA_REP_RES_ERR => "the residual kept failing (non-finite values)",
        sys::IDA_CONSTR_FAIL => "a constraint could not be met",
        sys::IDA_NO_RECOVERY => {
            "a recoverable residual failure could not be recovered at the first call"
        }
        sys::IDA_ILL_INPUT => "an input was invalid",
        _ => "see the SUNDIALS IDA user guide",
    }
}

fn flag_name(flag: c_int) -> String {
    // SAFETY: IDAGetReturnFlagName returns a malloc'd NUL-terminated string (or NULL), which we
    // copy and then free with libc's free, as its documentation requires.
    unsafe {
        let p = sys::IDAGetReturnFlagName(flag as c_long);
        if p.is_null() {
            return format!("flag {flag}");
        }
        let s = std::ffi::CStr::from_ptr(p).to_string_lossy().into_owned();
        free(p as *mut c_void);
        s
    }
}

extern "C" {
    fn free(p: *mut c_void);
    /// IDA's interpolant at `t` within the last step, y into `yret` and y' into `ypret`: the
    /// function IDA_NORMAL's own landings use (`ida.c`; external, though not in the public
    /// header), so that a landing is the same bits whichever way it is reached. IDAGetDky
    /// sums the same polynomial in another order.
    fn IDAGetSolution(
        ida_mem: *mut c_void,
        t: f64,
        yret: sys::N_Vector,
        ypret: sys::N_Vector,
    ) -> c_int;
}

extern "C" fn residual_cb<S: Dae>(
    t: f64,
    y: sys::N_Vector,
    yp: sys::N_Vector,
    r: sys::N_Vector,
    data: *mut c_void,
) -> c_int {
    // SAFETY: `data` is the Box<Callback<S>> registered with IDASetUserData; it outlives the IDA
    // memory, and IDA calls back on this thread only. The vectors are serial N_Vectors of length
    // `n` created or checked by us.
    let cb = unsafe { &mut *(data as *mut Callback<S>) };
    let n = cb.n;
    let (y, yp, r) = unsafe {
        (
            std::slice::from_raw_parts(sys::N_VGetArrayPointer(y), n),
            std::slice::from_raw_parts(sys::N_VGetArrayPointer(yp), n),
            std::slice::from_raw_parts_mut(sys::N_VGetArrayPointer(r), n),
        )
    };
    match catch_unwind(AssertUnwindSafe(|| cb.system.residual(t, y, yp, r))) {
        Ok(Ok(())) => {
            if r.iter().all(|x| x.is_finite()) {
                0
            } else {
                1
            }
        }
        Ok(Err(Recoverable)) => 1,
        Err(payload) => {
            cb.panic = Some(payload);
            -1
        }
    }
}

extern "C" fn root_cb<S: Dae>(
    t: f64,
    y: sys::N_Vector,
    yp: sys::N_Vector,
    g: *mut f64,
    data: *mut c_void,
) -> c_int {
    // SAFETY: as in residual_cb; `g` has room for the `root_count()` values registered with
    // IDARootInit.
    let cb = unsafe { &mut *(data as *mut Callback<S>) };
    let n = cb.n;
    let m = cb.system.root_count();
    let (y, yp, g) = unsafe {
        (
            std::slice::from_raw_parts(sys::N_VGetArrayPointer(y), n),
            std::slice::from_raw_parts(sys::N_VGetArrayPointer(yp), n),
            std::slice::from_raw_parts_mut(g, m),
        )
    };
    match catch_unwind(AssertUnwindSafe(|| cb.system.roots(t, y, yp, g))) {
        Ok(()) => 0,
        Err(payload) => {
            cb.panic = Some(payload);
            -1
        }
    }
}

#[allow(clippy::too_many_arguments)]
extern "C" fn jacobian_cb<S: Dae>(
    t: f64,
    cj: f64,
    y: sys::N_Vector,
    yp: sys::N_Vector,
    _r: sys::N_Vector,
    jac: sys::SUNMatrix,
    data: *mut c_void,
    _t1: sys::N_Vector,
    _t2: sys::N_Vector,
    _t3: sys::N_Vector,
) -> c_int {
    // SAFETY: as in residual_cb; `jac` is the dense n*n matrix we created, whose data is a
    // column-major array of n*n reals.
    let cb = unsafe { &mut *(data as *mut Callback<S>) };
    let n = cb.n;
    let (y, yp, jd) = unsafe {
        (
            std::slice::from_raw_parts(sys::N_VGetArrayPointer(y), n),
            std::slice::from_raw_parts(sys::N_VGetArrayPointer(yp), n),
            std::slice::from_raw_parts_mut(sys::SUNDenseMatrix_Data(jac), n * n),
        )
    };
    match catch_unwind(AssertUnwindSafe(|| cb.system.jacobian(t, cj, y, yp, jd))) {
        Ok(Some(Ok(()))) => {
            if jd.iter().all(|x| x.is_finite()) {
                0
            } else {
                1
            }
        }
        Ok(Some(Err(Recoverable))) | Ok(None) => 1,
        Err(payload) => {
            cb.panic = Some(payload);
            -1
        }
    }
}

impl<S: Dae> Ida<S> {
    /// Sets IDA up at `t0` with start values `y0`, `yp0`. `differential[i]` says whether unknown
    /// i appears differentiated (IDASetId); `exact_jacobian` uses `Dae::jacobian`.
    pub fn new(
        system: S,
        t0: f64,
        y0: &[f64],
        yp0: &[f64],
        differential: &[bool],
        opts: &Options,
        exact_jacobian: bool,
    ) -> Result<Ida<S>, IdaError> {
        let n = system.size();
        if y0.len() != n || yp0.len() != n || differential.len() != n || opts.atol.len() != n {
            return Err(IdaError::Setup(format!(
                "vector lengths differ from the system size {n}"
            )));
        }
        if n == 0 {
            return Err(IdaError::Setup("the system has no unknowns".into()));
        }
        let mut scale = opts.scale.clone();
        scale.resize(n, None);
        let mut scale_group = opts.scale_group.clone();
        scale_group.resize(n, None);
        let groups = scale_group
            .iter()
            .flatten()
            .map(|g| *g as usize + 1)
            .max()
            .unwrap_or(0);
        let callback = Box::new(Callback {
            system,
            n,
            panic: None,
            rtol: opts.rtol,
            atol: opts.atol.clone(),
            scale,
            scale_group,
            group_size: vec![0.0; groups],
            csc: None,
        });
        let mut ida = Ida {
            ctx: std::ptr::null_mut(),
            mem: std::ptr::null_mut(),
            y: std::ptr::null_mut(),
            yp: std::ptr::null_mut(),
            mat: std::ptr::null_mut(),
            ls: std::ptr::null_mut(),
            callback,
            n,
            step_end: None,
            pending_root: None,
            max_steps: opts.max_steps,
        };
        let setup = |what: &str| IdaError::Setup(what.to_string());
        // SAFETY: each handle is created here, checked for NULL, and stored in `ida` at once, so
        // Drop frees whatever was made even when a later step fails. Vectors are serial or
        // OpenMP, both contiguous arrays of length n, filled through their data pointers within
        // bounds.
        unsafe {
            if sys::SUNContext_Create(0, &mut ida.ctx) != 0 || ida.ctx.is_null() {
                return Err(setup("SUNContext_Create failed"));
            }
            // We report errors ourselves; SUNDIALS' default handler would print to stderr.
            sys::SUNContext_ClearErrHandlers(ida.ctx);
            let ni = n as i64;
            // OpenMP vectors split every operation over `threads`; IDA clones this kind.
            let threads = opts.vector_threads.clamp(1, 2) as i32;
            let ctx = ida.ctx;
            let new_vec = |ni: i64| {
                if threads > 1 {
                    sys::N_VNew_OpenMP(ni, threads, ctx)
                } else {
                    sys::N_VNew_Serial(ni, ctx)
                }
            };
            ida.y = new_vec(ni);
            ida.yp = new_vec(ni);
            let id = new_vec(ni);
            let atol = new_vec(ni);
            if ida.y.is_null() || ida.yp.is_null() || id.is_null() || atol.is_null() {
                for v in [id, atol] {
                    if !v.is_null() {
                        sys::N_VDestroy(v);
                    }
                }
                return Err(setup("N_VNew_Serial / N_VNew_OpenMP failed"));
            }
            // Fused vector operations: IDA's predictor and step completion then pass over the
            // history arrays once instead of once per term (its clones inherit the setting).
            if threads > 1 {
                sys::N_VEnableFusedOps_OpenMP(ida.y, 1);
                sys::N_VEnableFusedOps_OpenMP(ida.yp, 1);
            } else {
                sys::N_VEnableFusedOps_Serial(ida.y, 1);
                sys::N_VEnableFusedOps_Serial(ida.yp, 1);
            }
            std::slice::from_raw_parts_mut(sys::N_VGetArrayPointer(ida.y), n).copy_from_slice(y0);
            std::slice::from_raw_parts_mut(sys::N_VGetArrayPointer(ida.yp), n).copy_from_slice(yp0);
            for (k, d) in differential.iter().enumerate() {
                *sys::N_VGetArrayPointer(id).add(k) = if *d { 1.0 } else { 0.0 };
            }
            std::slice::from_raw_parts_mut(sys::N_VGetArrayPointer(atol), n)
                .copy_from_slice(&opts.atol);
            ida.mem = sys::IDACreate(ida.ctx);
            let mut rc = if ida.mem.is_null() { -1 } else { 0 };
            let step = |rc: &mut c_int, r: c_int| {
                if *rc == 0 {
                    *rc = r;
                }
            };
            if rc == 0 {
                step(
                    &mut rc,
                    sys::IDAInit(ida.mem, Some(residual_cb::<S>), t0, ida.y, ida.yp),
                );
                if opts.scale.iter().any(Option::is_some)
                    || opts.scale_group.iter().any(Option::is_some)
                {
                    step(
                        &mut rc,
                        sys::IDAWFtolerances(ida.mem, Some(weights_cb::<S>)),
                    );
                } else {
                    step(&mut rc, sys::IDASVtolerances(ida.mem, opts.rtol, atol));
                }
                if opts.suppress_algebraic {
                    step(&mut rc, sys::IDASetSuppressAlg(ida.mem, 1));
                }
                step(
                    &mut rc,
                    sys::IDASetUserData(
                        ida.mem,
                        &mut *ida.callback as *mut Callback<S> as *mut c_void,
                    ),
                );
                step(&mut rc, sys::IDASetId(ida.mem, id));
                step(
                    &mut rc,
                    sys::IDASetMaxNumSteps(ida.mem, opts.max_steps as c_long),
                );
                if let Some(h) = opts.max_step {
                    step(&mut rc, sys::IDASetMaxStep(ida.mem, h));
                }
            }
            // IDA copies id and atol.
            sys::N_VDestroy(id);
            sys::N_VDestroy(atol);
            if rc != 0 {
                return Err(IdaError::Setup(format!(
                    "IDA initialisation failed: {}",
                    flag_name(rc)
                )));
            }
            let mut rc;
            if opts.sparse {
                let Some((col_ptr, row_idx)) = ida.callback.system.sparsity() else {
                    return Err(setup("the sparse solver needs the Jacobian's pattern"));
                };
                let nnz = row_idx.len();
                let lu =
                    SparseLu::new(n, col_ptr.clone(), row_idx.clone()).map_err(IdaError::Setup)?;
                ida.mat =
                    sys::SUNSparseMatrix(ni, ni, nnz.max(1) as i64, sys::CSC_MAT as c_int, ida.ctx);
                if ida.mat.is_null() {
                    return Err(setup("SUNSparseMatrix failed"));
                }
                ida.ls = faer_linear_solver(ida.ctx, lu, n);
                if ida.ls.is_null() {
                    return Err(setup("SUNLinSolNewEmpty failed"));
                }
                ida.callback.csc = Some(Csc {
                    col_ptr: col_ptr.iter().map(|&x| x as i64).collect(),
                    row_idx: row_idx.iter().map(|&x| x as i64).collect(),
                    values: vec![0.0; nnz],
                });
                rc = sys::IDASetLinearSolver(ida.mem, ida.ls, ida.mat);
                if rc == 0 {
                    rc = sys::IDASetJacFn(ida.mem, Some(jacobian_sparse_cb::<S>));
                }
            } else {
                ida.mat = sys::SUNDenseMatrix(ni, ni, ida.ctx);
                if ida.mat.is_null() {
                    return Err(setup("SUNDenseMatrix failed"));
                }
                ida.ls = sys::SUNLinSol_Dense(ida.y, ida.mat, ida.ctx);
                if ida.ls.is_null() {
                    return Err(setup("SUNLinSol_Dense failed"));
                }
                rc = sys::IDASetLinearSolver(ida.mem, ida.ls, ida.mat);
                if rc == 0 && exact_jacobian {
                    rc = sys::IDASetJacFn(ida.mem, Some(jacobian_cb::<S>));
                }
            }
            let roots = ida.callback.system.root_count();
            if rc == 0 && roots > 0 {
                rc = sys::IDARootInit(ida.mem, roots as c_int, Some(root_cb::<S>));
                // An event function that stays zero (a friction force in a model at rest) is
                // expected; SUNDIALS would otherwise print a warning.
                if rc == 0 {
                    rc = sys::IDASetNoInactiveRootWarn(ida.mem);
                }
                // IDA copies the `roots` directions into its own array during the call.
                let mut directions = ida.callback.system.root_directions();
                if rc == 0 && directions.len() == roots {
                    rc = sys::IDASetRootDirection(ida.mem, directions.as_mut_ptr());
                }
            }
            if rc != 0 {
                return Err(IdaError::Setup(format!(
                    "IDA linear solver setup failed: {}",
                    flag_name(rc)
                )));
            }
        }
        Ok(ida)
    }

    fn resume_panic(&mut self) {
        if let Some(p) = self.callback.panic.take() {
            resume_unwind(p);
        }
    }

    /// Corrects the algebraic unknowns and the derivatives of the differential ones
    /// (IDACalcIC with IDA_YA_YDP_INIT), then reads them back.
    pub fn calc_ic(&mut self, tout1: f64) -> Result<(), IdaError> {
        // SAFETY: `mem`, `y`, `yp` are valid handles owned by self.
        let rc = unsafe { sys::IDACalcIC(self.mem, sys::IDA_YA_YDP_INIT, tout1) };
        self.resume_panic();
        if rc < 0 {
            return Err(IdaError::InitialConditions {
                flag: flag_name(rc),
                meaning: meaning(rc),
            });
        }
        // SAFETY: as above; IDACalcIC does not write back into our vectors by itself.
        unsafe { sys::IDAGetConsistentIC(self.mem, self.y, self.yp) };
        Ok(())
    }

    /// Stops the integrator exactly at `t` (a waveform breakpoint).
    pub fn set_stop_time(&mut self, t: f64) {
        // SAFETY: valid handle.
        unsafe { sys::IDASetStopTime(self.mem, t) };
    }

    /// Integrates to `tout` (interpolated output), or to a stop time before it. Returns the time
    /// reached.
    pub fn solve_to(&mut self, tout: f64) -> Result<f64, IdaError> {
        self.solve_until(tout).map(|r| r.t)
    }

    /// Restarts the integrator at `t` from `y`, `y'` (after an input jumps at a breakpoint);
    /// follow with [`Ida::calc_ic`].
    pub fn reinit(&mut self, t: f64, y: &[f64], yp: &[f64]) -> Result<(), IdaError> {
        let n = self.n;
        if y.len() != n || yp.len() != n {
            return Err(IdaError::Setup(
                "reinit vectors have the wrong length".into(),
            ));
        }
        // SAFETY: `y`, `yp` are serial vectors of length n owned by self; IDAReInit copies them.
        let rc = unsafe {
            std::slice::from_raw_parts_mut(sys::N_VGetArrayPointer(self.y), n).copy_from_slice(y);
            std::slice::from_raw_parts_mut(sys::N_VGetArrayPointer(self.yp), n).copy_from_slice(yp);
            sys::IDAReInit(self.mem, t, self.y, self.yp)
        };
        self.step_end = None;
        self.pending_root = None;
        if rc != 0 {
            return Err(IdaError::Setup(format!(
                "IDAReInit failed: {}",
                flag_name(rc)
            )));
        }
        Ok(())
    }

    /// The step size IDA used last (0 before the first step).
    pub fn last_step(&self) -> f64 {
        let mut h = 0.0;
        // SAFETY: valid handle and out-pointer.
        unsafe { sys::IDAGetLastStep(self.mem, &mut h) };
        h
    }

    /// The first step IDA tries after the next (re)initialization; 0 lets IDA choose.
    pub fn set_init_step(&mut self, h: f64) {
        // SAFETY: valid handle; IDASetInitStep stores the value (IDAReInit keeps it).
        unsafe { sys::IDASetInitStep(self.mem, h) };
    }

    /// Whether algebraic unknowns are left out of the local error test from now on.
    pub fn set_suppress_algebraic(&mut self, on: bool) {
        // SAFETY: valid handle; IDASetSuppressAlg stores the flag, and the id vector it relies on
        // was set when the integrator was made.
        unsafe { sys::IDASetSuppressAlg(self.mem, on as c_int) };
    }

    /// Which root functions crossed zero at the last root return (+1 rising, -1 falling, 0 not).
    pub fn root_info(&self) -> Vec<i32> {
        let m = self.callback.system.root_count();
        let mut info = vec![0 as c_int; m];
        if m > 0 {
            // SAFETY: valid handle; `info` has room for the m roots registered.
            unsafe { sys::IDAGetRootInfo(self.mem, info.as_mut_ptr()) };
        }
        // c_int is i32 here, not on every target.
        #[allow(clippy::unnecessary_cast)]
        info.into_iter().map(|x| x as i32).collect()
    }

    /// Like [`Ida::solve_to`], and says whether it stopped at a root of the event functions.
    ///
    /// What IDA_NORMAL returns, step by step in IDA_ONE_STEP: IDA_NORMAL searches for roots
    /// up to each landing inside a step and then again from it to the step's end, which took
    /// an interpolation and an evaluation of the event functions more per landing (the
    /// clipper's 6000 samples in 9500 steps: 15 % of its run). Here each step is searched
    /// once, when taken, and a landing inside a step already searched is IDA's interpolant
    /// there (`IDAGetSolution`, as IDA_NORMAL's own). A root is returned where IDA finds it
    /// (the search's bracket is the whole step, so its last bits can differ from IDA_NORMAL's);
    /// a stop time and the step limit (`Options::max_steps` between two landings, reported
    /// as IDA_TOO_MUCH_WORK) act as in IDA_NORMAL.
    pub fn solve_until(&mut self, tout: f64) -> Result<Reached, IdaError> {
        let _flush = FlushSubnormals::new();
        let mut steps = 0i64;
        loop {
            let root = self.pending_root.filter(|&tr| tr <= tout);
            let known = self.pending_root.or(self.step_end);
            if let Some(tn) = root.or(known.filter(|&tn| tout <= tn)) {
                // Also at the step's end or at the root: y and y' may hold an earlier
                // landing's values.
                // SAFETY: valid handles; `tn` lies in the last step IDA took (after the last
                // landing, which is at or after that step's start).
                let rc = unsafe { IDAGetSolution(self.mem, tn.min(tout), self.y, self.yp) };
                if rc < 0 {
                    return Err(self.failure(rc, tout));
                }
                self.pending_root = self.pending_root.filter(|_| root.is_none());
                return Ok(Reached {
                    t: tn.min(tout),
                    root: root.is_some(),
                });
            }
            if steps >= self.max_steps {
                return Err(self.failure(sys::IDA_TOO_MUCH_WORK, tout));
            }
            steps += 1;
            let mut tret = 0.0;
            // SAFETY: valid handles; `tret` is a valid out-pointer.
            let rc = unsafe {
                sys::IDASolve(
                    self.mem,
                    tout,
                    &mut tret,
                    self.y,
                    self.yp,
                    sys::IDA_ONE_STEP,
                )
            };
            self.resume_panic();
            self.step_end = None;
            if rc < 0 {
                return Err(self.failure(rc, tret));
            }
            if rc == sys::IDA_ROOT_RETURN as c_int {
                if tret > tout {
                    // Beyond the landing: the landing first, the root at a later call.
                    self.pending_root = Some(tret);
                    continue;
                }
                return Ok(Reached {
                    t: tret,
                    root: true,
                });
            }
            self.step_end = Some(tret);
            if rc == sys::IDA_TSTOP_RETURN as c_int {
                return Ok(Reached {
                    t: tret,
                    root: false,
                });
            }
        }
    }

    /// IDA's failure `rc` with the time and step it failed at (`t` when IDA has none).
    fn failure(&self, rc: c_int, t: f64) -> IdaError {
        let (mut t, mut h) = (t, 0.0);
        // SAFETY: valid handle and out-pointers.
        unsafe {
            sys::IDAGetCurrentTime(self.mem, &mut t);
            sys::IDAGetLastStep(self.mem, &mut h);
        }
        IdaError::Failed {
            flag: flag_name(rc),
            meaning: meaning(rc),
            t,
            h,
        }
    }

    /// The unknown with the largest weighted local error estimate of the last step: after an
    /// error-test failure, the variable that forced the step down.
    pub fn worst_local_error(&self) -> Option<usize> {
        let n = self.n;
        // SAFETY: valid handle and context; the two vectors are created here, filled by IDA,
        // read within bounds and destroyed before returning.
        unsafe {
            let ele = sys::N_VNew_Serial(n as i64, self.ctx);
            let ewt = sys::N_VNew_Serial(n as i64, self.ctx);
            if ele.is_null() || ewt.is_null() {
                for v in [ele, ewt] {
                    if !v.is_null() {
                        sys::N_VDestroy(v);
                    }
                }
                return None;
            }
            let ok = sys::IDAGetEstLocalErrors(self.mem, ele) == 0
                && sys::IDAGetErrWeights(self.mem, ewt) == 0;
            let mut worst = None;
            if ok {
                let e = std::slice::from_raw_parts(sys::N_VGetArrayPointer(ele), n);
                let w = std::slice::from_raw_parts(sys::N_VGetArrayPointer(ewt), n);
                let mut best = 0.0;
                for i in 0..n {
                    let v = (e[i] * w[i]).abs();
                    if v > best {
                        best = v;
                        worst = Some(i);
                    }
                }
            }
            sys::N_VDestroy(ele);
            sys::N_VDestroy(ewt);
            worst
        }
    }

    pub fn y(&self) -> &[f64] {
        // SAFETY: `y` is a serial vector of length n owned by self.
        unsafe { std::slice::from_raw_parts(sys::N_VGetArrayPointer(self.y), self.n) }
    }
    pub fn yp(&self) -> &[f64] {
        // SAFETY: as for `y`.
        unsafe { std::slice::from_raw_parts(sys::N_VGetArrayPointer(self.yp), self.n) }
    }
    pub fn system(&mut self) -> &mut S {
        &mut self.callback.system
    }

    // `c_long` is i64 here but i32 on some targets: the conversions are not useless everywhere.
    #[allow(clippy::useless_conversion)]
    pub fn stats(&self) -> Stats {
        let mut s = [0 as c_long; 7];
        // SAFETY: valid handle; each getter writes one c_long.
        unsafe {
            sys::IDAGetNumSteps(self.mem, &mut s[0]);
            sys::IDAGetNumResEvals(self.mem, &mut s[1]);
            sys::IDAGetNumJacEvals(self.mem, &mut s[2]);
            sys::IDAGetNumNonlinSolvIters(self.mem, &mut s[3]);
            sys::IDAGetNumErrTestFails(self.mem, &mut s[4]);
            sys::IDAGetNumNonlinSolvConvFails(self.mem, &mut s[5]);
            sys::IDAGetNumLinSolvSetups(self.mem, &mut s[6]);
        }
        Stats {
            steps: i64::from(s[0]),
            residual_evals: i64::from(s[1]),
            jacobian_evals: i64::from(s[2]),
            nonlinear_iters: i64::from(s[3]),
            error_test_fails: i64::from(s[4]),
            nonlinear_conv_fails: i64::from(s[5]),
            linear_setups: i64::from(s[6]),
        }
    }
}

impl<S: Dae> Drop for Ida<S> {
    fn drop(&mut self) {
        // SAFETY: every handle is either NULL or owned by self and freed once, solver objects
        // before the context they were created in.
        unsafe {
            if !self.mem.is_null() {
                sys::IDAFree(&mut self.mem);
            }
            if !self.ls.is_null() {
                sys::SUNLinSolFree(self.ls);
            }
            if !self.mat.is_null() {
                sys::SUNMatDestroy(self.mat);
            }
            for v in [self.y, self.yp] {
                if !v.is_null() {
                    sys::N_VDestroy(v);
                }
            }
            if !self.ctx.is_null() {
                sys::SUNContext_Free(&mut self.ctx);
            }
        }
    }
}
