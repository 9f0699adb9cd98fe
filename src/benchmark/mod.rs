//! The benchmark as a layer of its own, on the generic engine: its two systems ([`systems`]),
//! the controller modes ([`mode`]), its runs ([`run`]: a run's settings, J1-J10 of a recording), the criteria
//! J1-J10 and realizability ([`metrics`]), the outer loop's margins ([`outer_loop`]) and the
//! paper's published tables as data ([`paper`]).

pub mod metrics;
pub mod mode;
pub mod outer_loop;
pub mod paper;
pub mod run;
pub mod systems;

/// The benchmark's three ground motions, by their built-in names, in the reports' order.
pub const RECORDS: [&str; 3] = ["el-centro", "kobe", "morgan-hill"];
