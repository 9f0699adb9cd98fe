//! marths: the master and command-line front end of the marths RTHS test bench.
//!
//! The crate is cut in three layers, each a folder:
//!
//! * [`engine`]: what a co-simulation needs and nothing else: importing FMUs ([`engine::fmu`]),
//!   SSP system descriptions ([`engine::ssp`]), the stepping of a coupled system
//!   ([`engine::cosim`]), the benchmark's runs built on it ([`engine::run`]) and the evaluation
//!   criteria J1-J10 ([`engine::metrics`]).
//! * [`commands`]: one module per subcommand of the `marths` binary; each computes with the
//!   engine and hands its results, as data, to the report layer.
//! * [`report`]: how results are written for people: figures ([`report::plot`]) and the
//!   text of the bench and real-time reports ([`report::bench`]).
//! * [`serve`]: the virtual laboratory as an element server for OpenSees (`marths serve`).

pub mod commands;
pub mod engine;
pub mod report;
pub mod serve;
