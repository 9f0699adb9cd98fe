//! marths: the master and command-line front end of the marths RTHS test bench.
//!
//! The crate is cut in layers, each a folder, each importing only the layers below it
//! (docs/architecture.md):
//!
//! * [`cli`]: one module per subcommand of the `marths` binary: its arguments, one call of an
//!   operation and one of the report layer.
//! * [`report`]: how results are written for people: text from templates
//!   (`src/report/templates/`), figures ([`report::plot`]); it reads the operations' data types.
//! * [`ops`]: the work, returning data: the study engine, the real-time executor, the bench and
//!   its peers, the design analysis, the reproduction, a run.
//! * [`benchmark`]: the benchmark on the engine: the paper's tables as data.
//! * [`engine`]: what a co-simulation needs and nothing else: importing FMUs ([`engine::fmu`]),
//!   SSP system descriptions ([`engine::ssp`]), the stepping of a coupled system
//!   ([`engine::cosim`]), runs ([`engine::run`]) and statistics ([`engine::stats`]).

pub mod benchmark;
pub mod cli;
pub mod engine;
pub mod ops;
pub mod report;
