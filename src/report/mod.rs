//! Output for people: figures ([`plot`]), the template renderer ([`template`]) and the reports
//! built with them from the commands' results ([`reproduce`], [`campaign`]). The commands compute
//! and hand over data; the words live in `src/report/templates/`.

pub mod campaign;
pub mod plot;
pub mod reproduce;
pub mod template;
