//! Output for people: figures ([`plot`]), the template renderer ([`template`]) and the texts and
//! reports built with them from the operations' data ([`design`], [`identify`], [`rig`], [`run`], [`reproduce`],
//! [`campaign`], [`bench`](mod@bench) for `marths bench` and `marths realtime`). The words live in
//! `src/report/templates/` and `src/report/bench/templates/`. Nothing in [`crate::ops`] imports
//! this layer.

pub mod bench;
pub mod campaign;
pub mod design;
pub mod identify;
pub mod plot;
pub mod reproduce;
pub mod rig;
pub mod run;
pub mod template;
