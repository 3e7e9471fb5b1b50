//! The solver: a DAE `F(t, y, y') = 0` integrated by SUNDIALS IDA.
//!
//! Contract: [`ida`] is the only module with `unsafe` code. It owns every SUNDIALS handle (freed
//! on drop, objects before their context), catches panics in callbacks and resumes them after
//! the IDA call returns, turns return flags into [`IdaError`] with the time and step size, and
//! never prints (SUNDIALS' own error handlers are cleared). A residual that reports a recoverable
//! failure (a non-finite value) makes IDA cut its step. This module does not know about models:
//! the equations stage hands it a [`Dae`].

pub mod ida;

pub mod sparse;
pub mod system;

pub use ida::{Ida, IdaError, Reached, Stats};

/// A recoverable failure of a residual or Jacobian evaluation (IDA retries with a smaller step).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Recoverable;

/// The system IDA integrates.
pub trait Dae {
    fn size(&self) -> usize;
    /// `r = F(t, y, y')`.
    fn residual(&mut self, t: f64, y: &[f64], yp: &[f64], r: &mut [f64])
        -> Result<(), Recoverable>;
    /// `J = dF/dy + cj*dF/dy'` into a dense column-major n*n array. Returning None leaves the
    /// Jacobian to IDA's difference quotients.
    fn jacobian(
        &mut self,
        _t: f64,
        _cj: f64,
        _y: &[f64],
        _yp: &[f64],
        _jac: &mut [f64],
    ) -> Option<Result<(), Recoverable>> {
        None
    }
    /// The Jacobian's pattern in CSC form (column pointers, row indices, rows sorted), for the
    /// sparse solver; None: dense only.
    fn sparsity(&self) -> Option<(Vec<usize>, Vec<usize>)> {
        None
    }
    /// `dF/dy + cj*dF/dy'` as values in the order of [`Dae::sparsity`].
    fn jacobian_csc(
        &mut self,
        _t: f64,
        _cj: f64,
        _y: &[f64],
        _yp: &[f64],
        _values: &mut [f64],
    ) -> Result<(), Recoverable> {
        Err(Recoverable)
    }
    /// Number of event functions whose zero crossings IDA locates.
    fn root_count(&self) -> usize {
        0
    }
    /// The event functions `g(t, y, y')`.
    fn roots(&mut self, _t: f64, _y: &[f64], _yp: &[f64], _g: &mut [f64]) {}
    /// Per event function, the crossings IDA reports: 1 rising only, -1 falling only, 0 both.
    /// Empty: both, for every function.
    fn root_directions(&self) -> Vec<i32> {
        Vec::new()
    }
}

/// Integration settings.
#[derive(Clone, Debug)]
pub struct Options {
    pub rtol: f64,
    /// One absolute tolerance per unknown.
    pub atol: Vec<f64>,
    pub max_steps: i64,
    pub max_step: Option<f64>,
    /// Per unknown, a fixed size that replaces |y| in the error weight `rtol*|y| + atol`: an
    /// angle is accurate to rtol of a radian, not of the many radians it has turned.
    pub scale: Vec<Option<f64>>,
    /// Per unknown, a group whose largest |y| is the size of each member's error weight (at
    /// least its own |y|): the energy audit's integrals, where a component whose net power is
    /// zero (an ideal transformer) integrates to rounding and would otherwise be held to a
    /// relative error of rounding.
    pub scale_group: Vec<Option<u32>>,
    /// Leave the algebraic unknowns out of the local error test (IDASetSuppressAlg).
    pub suppress_algebraic: bool,
    /// faer's sparse LU on a CSC Jacobian instead of SUNDIALS' dense LU.
    pub sparse: bool,
    /// Threads for IDA's vector operations: 1 (serial vectors) or 2 (OpenMP vectors; more is
    /// taken as 2, because with two partial sums the order of adding them cannot change the
    /// result, and with three it could).
    pub vector_threads: usize,
}

impl Options {
    pub fn new(n: usize, rtol: f64, atol: f64) -> Options {
        Options {
            rtol,
            atol: vec![atol; n],
            max_steps: 1_000_000,
            max_step: None,
            scale: Vec::new(),
            scale_group: Vec::new(),
            suppress_algebraic: false,
            sparse: false,
            vector_threads: 1,
        }
    }
}
