//! The marths_plant model: the virtual laboratory (uncertain servo-hydraulic actuators, coupler,
//! specimen, sensors). Physics only; the FMI 2.0 export lives in the thin `cdylib` crate beside it.

pub mod fmu;
pub mod laboratory;
pub mod rig_plant;
pub mod uncertainty;
