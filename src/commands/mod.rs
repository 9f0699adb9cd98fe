//! One module per `marths` subcommand.

pub mod bench;
pub mod campaign;
pub mod design;
pub mod metrics;
pub mod package;
pub mod realtime;
pub mod reproduce;
pub mod run;
pub mod serve;
pub mod tune;
