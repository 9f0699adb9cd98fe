//! The benchmark as a layer of its own, on the generic engine: the paper's published tables
//! ([`paper`]).

pub mod paper;

/// The benchmark's three ground motions, by their built-in names, in the reports' order.
pub const RECORDS: [&str; 3] = ["el-centro", "kobe", "morgan-hill"];
