//! Linear-systems numerics for RCHP (Xie et al., 2025), written on nalgebra: no LAPACK, no FMI, no I/O.
//!
//! * [`StateSpace`]: continuous or discrete LTI systems; [`Zpk`] data to well-conditioned modal
//!   realisations; series, parallel, feedback; frequency response and singular values.
//! * [`linalg`]: matrix exponential, matrix sign function, Lyapunov solvers.
//! * [`riccati`]: continuous (sign function + Newton refinement) and discrete (structured doubling)
//!   algebraic Riccati equations, each with a residual check.
//! * [`discretize`]: zero-order hold (exact, via the matrix exponential) and Tustin.
//! * [`loopshaping`]: Glover-McFarlane normalised-coprime-factor loop shaping.
//! * [`analysis`]: step responses, settling time, delay versus frequency.
//! * [`lqg`]: LQR, steady-state Kalman estimator, LQG tracker with integral action.
//! * [`extrapolation`]: polynomial (Lagrange) extrapolation of any order.
//! * [`rchp`]: the RCHP design (loop shaping + per-channel extrapolation horizon from the closed-loop delay).
//! * [`kernels`]: the fixed-order dot and matrix-vector products (the same bits on every path).
//! * [`runtime`]: allocation-free execution of discrete systems (dense, and in real modal coordinates).

pub mod analysis;
pub mod discretize;
pub mod extrapolation;
pub mod kernels;
pub mod linalg;
pub mod loopshaping;
pub mod lqg;
pub mod rchp;
pub mod riccati;
pub mod runtime;
pub mod ss;
pub mod zpk;

pub use ss::StateSpace;
pub use zpk::Zpk;

/// Dense real matrix used throughout.
pub type Mat = nalgebra::DMatrix<f64>;
/// Complex scalar.
pub type C64 = nalgebra::Complex<f64>;

/// Everything that can go wrong in a design.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum ControlError {
    /// Matrices or systems whose sizes do not fit together (the text names the operation and the
    /// sizes), or an empty input where at least one element is needed.
    #[error("dimension mismatch: {0}")]
    Dimension(String),
    /// A matrix that had to be inverted or factorised is singular to working precision; the text
    /// names the operation.
    #[error("singular matrix in {0}")]
    Singular(&'static str),
    /// An iteration (matrix sign function, doubling, QR/SVD) stopped at its iteration limit, or
    /// diverged to non-finite values, before its relative change fell below the tolerance.
    #[error(
        "{what} did not converge in {iterations} iterations (last relative change {change:.3e})"
    )]
    NoConvergence {
        /// The iteration that failed, e.g. `"lyap sign iteration"` or `"balreal SVD"`.
        what: &'static str,
        /// Iterations performed (the limit).
        iterations: usize,
        /// Relative change of the iterate in the last iteration (1-norm, dimensionless; NaN where
        /// the method has no such measure).
        change: f64,
    },
    /// A Riccati equation without a usable stabilising solution: no candidate could be formed
    /// (the Hamiltonian sign function or the subspace solve failed) or it leaves a relative
    /// residual above the tolerance.
    #[error(
        "{what}: no stabilising solution (relative residual {residual:.3e}); the problem is ill-posed, \
         e.g. an uncontrollable/unobservable mode on the imaginary axis"
    )]
    NoStabilisingSolution {
        /// The equation, `"continuous Riccati equation"` or `"discrete Riccati equation"`.
        what: &'static str,
        /// Relative residual of the candidate solution in the Frobenius norm (see
        /// [`riccati::care_residual`] and [`riccati::dare_residual`]); NaN when no candidate could
        /// be formed.
        residual: f64,
    },
    /// A system that must be stable (for a Lyapunov equation, a balanced realisation or a closed
    /// loop) has an eigenvalue in the closed right half plane (continuous) or on or outside the
    /// unit circle (discrete); the text names the system.
    #[error("{0} is unstable")]
    Unstable(String),
    /// A parameter outside its domain (a negative sample time, a zero order, a non-finite
    /// weight...); the text says which and why.
    #[error("invalid parameter: {0}")]
    InvalidParameter(String),
}

/// The result of every fallible computation in this crate.
pub type Result<T> = std::result::Result<T, ControlError>;
