//! The command line: one module per `marths` subcommand, each its clap arguments and a `main`
//! that calls an operation ([`crate::ops`]) and prints or writes what the report layer
//! ([`crate::report`]) makes of its data. No command imports another.

pub mod bench;
pub mod campaign;
pub mod design;
pub mod identify;
pub mod metrics;
pub mod package;
pub mod realtime;
pub mod reproduce;
pub mod run;
pub mod serve;
pub mod tune;
