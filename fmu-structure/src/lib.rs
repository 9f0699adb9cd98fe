//! Frame substructure / reference structure (Newmark): the physics of the marths_structure FMU, without FMI.
//!
//! - [`Frame`]: M, C, K of the reference frame or of the numerical substructure (docs/benchmark.md "Reference
//!   structure", "Partition"), and its modes;
//! - [`Newmark`]: the average acceleration rule with the effective stiffness factorised once;
//! - [`Structure`]: the frame stepped at the communication points, with the interface outputs of
//!   interfaces.md (x, theta, x2, theta2, x3, theta3, actuator targets) and the timing convention documented
//!   in [`structure`].

pub mod frame;
pub mod newmark;
pub mod structure;

pub use frame::{Frame, FrameKind, Modes};
pub use newmark::{Newmark, NewmarkConstants};
pub use structure::{Outputs, State, StateError, Structure};
pub mod fmu;
