//! System identification of a rig from test data: the excitation it plays
//! ([`excite`]), the recording it gives back ([`recording`]), the frequency-response matrix with
//! coherence estimated from it ([`spectral`], Welch-averaged H1) and the continuous-time
//! transfer-function model fitted to that response ([`fit`], Sanathanan-Koerner iterations).
//! `docs/identification.md` describes the workflow, the choices and their sources.

pub mod excite;
pub mod fit;
pub mod recording;
pub mod spectral;

pub use marths_control::C64;

/// What went wrong in an identification step, with the reason (and, for a recording, where).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{0}")]
pub struct IdentError(pub String);

/// Shorthand for the crate's results.
pub type Result<T> = std::result::Result<T, IdentError>;

/// An [`IdentError`] from a formatted message.
macro_rules! ident_err {
    ($($arg:tt)*) => { $crate::IdentError(format!($($arg)*)) };
}
pub(crate) use ident_err;
