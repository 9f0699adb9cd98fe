//! The work behind the subcommands, returning data: no text for people, and no files written
//! except where a caller names them (an output folder, a JSON file) or hands a writer in
//! ([`reproduce::Writer`]). Nothing here imports the command line or the report layer.
//!
//! * [`campaign`]: the study engine (study files, shards, the resumable runner, the merge);
//! * [`realtime`]: the paced real-time executor and the operating system's real-time setup;
//! * [`bench`](mod@bench): the measurements of `marths bench`, with the peers' subprocess harness;
//! * [`design`]: the RCHP design analysis;
//! * [`identify`]: the test signal, the frequency-response estimate and the fitted rig file;
//! * [`reproduce`]: the paper's tables, figures' data and robustness study;
//! * [`rig`]: RCHP for a rig file: its design and its FMUs, tracking system and design JSON;
//! * [`serve`]: the virtual laboratory as an element server for OpenSees (`marths serve`);
//! * [`run`], [`package`], [`tune`]: one run of a system, the FMU packaging, the LQG weight search.

pub mod bench;
pub mod campaign;
pub mod design;
pub mod identify;
pub mod package;
pub mod realtime;
pub mod reproduce;
pub mod rig;
pub mod run;
pub mod serve;
pub mod tune;
