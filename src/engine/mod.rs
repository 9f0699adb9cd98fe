//! The co-simulation engine: FMU import, SSP, the coupled system, benchmark runs, J1-J10.

pub mod cosim;
pub mod fmu;
pub mod metrics;
pub mod outer_loop;
pub mod run;
pub mod ssp;
