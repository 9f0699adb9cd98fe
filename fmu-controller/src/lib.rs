//! The marths_controller model: RCHP (H-infinity loop shaping + polynomial extrapolation), the
//! loop-shaping controller alone, an LQG tracker, and open loop. Physics and design only; the
//! FMI 2.0 export lives in the thin `cdylib` crate beside this one.

pub mod controller;
pub mod design;
pub mod fmu;
mod instance;
mod parameters;
pub mod rig_fmu;
