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
//! * [`runtime`]: allocation-free execution of discrete systems and cascades.

pub mod analysis;
pub mod discretize;
pub mod extrapolation;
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
    #[error("dimension mismatch: {0}")]
    Dimension(String),
    #[error("singular matrix in {0}")]
    Singular(&'static str),
    #[error(
        "{what} did not converge in {iterations} iterations (last relative change {change:.3e})"
    )]
    NoConvergence {
        what: &'static str,
        iterations: usize,
        change: f64,
    },
    #[error(
        "{what}: no stabilising solution (relative residual {residual:.3e}); the problem is ill-posed, \
         e.g. an uncontrollable/unobservable mode on the imaginary axis"
    )]
    NoStabilisingSolution { what: &'static str, residual: f64 },
    #[error("{0} is unstable")]
    Unstable(String),
    #[error("invalid parameter: {0}")]
    InvalidParameter(String),
}

pub type Result<T> = std::result::Result<T, ControlError>;
