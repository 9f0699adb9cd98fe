//! Output for people: figures ([`plot`]), the template renderer ([`template`]) and the reports
//! built with them from the commands' results ([`reproduce`], [`campaign`],
//! [`bench`](mod@bench) for `marths bench` and `marths realtime`). The commands compute and hand
//! over data; the words live in `src/report/templates/` and `src/report/bench/templates/`.

pub mod bench;
pub mod campaign;
pub mod paper;
pub mod plot;
pub mod reproduce;
pub mod template;
