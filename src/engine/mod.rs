//! The co-simulation engine, generic: FMU import ([`fmu`]), SSP read and write ([`ssp`]), the
//! coupled system and its stepping ([`cosim`]), pacing it to the wall clock ([`pacing`]), runs and
//! their recordings ([`run`]) and the statistics of sampled signals ([`stats`]). Nothing here knows the benchmark.

pub mod cosim;
pub mod fmu;
pub mod pacing;
pub mod run;
pub mod ssp;
pub mod stats;
