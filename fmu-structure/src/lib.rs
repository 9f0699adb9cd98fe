//! Frame substructure / reference structure (Newmark): the physics of the marths_structure FMU, without FMI.
//!
//! - [`Frame`]: M, C, K of the reference frame or of the numerical substructure (docs/benchmark.md "Reference
//!   structure", "Partition"), and its modes;
//! - [`ModalNewmark`]: the average acceleration rule in modal coordinates, the step the structure
//!   takes; [`Newmark`]: the same rule on the equations (the textbook reference it is tested against);
//! - [`Structure`]: the frame stepped at the communication points, with the interface outputs of
//!   interfaces.md (x, theta, x2, theta2, x3, theta3, actuator targets) and the timing convention documented
//!   in [`structure`];
//! - [`fmu`]: the marths_structure FMU; [`rig_target`]: the marths_rig_target FMU, the targets of
//!   a tracking test for a rig file (a record through the reference frame, a sine sweep or a CSV
//!   file).

pub mod frame;
pub mod modal;
pub mod newmark;
pub mod structure;

pub use frame::{Frame, FrameKind, Modes};
pub use modal::ModalNewmark;
pub use newmark::{Newmark, NewmarkConstants};
pub use structure::{EquationState, Outputs, State, StateError, Structure};
pub mod fmu;
pub mod rig_target;
