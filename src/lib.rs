//! marths: the master and command-line front end of the marths RTHS test bench.
//!
//! * [`design`]: the RCHP design report (`marths design`).
//! * [`plot`]: PNG figures.

pub mod bench;
pub mod cosim;
pub mod design;
pub mod fmu;
pub mod metrics;
pub mod package;
pub mod plot;
pub mod realtime;
pub mod reproduce;
pub mod run;
pub mod ssp;
pub mod tune;
