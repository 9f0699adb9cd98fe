//! Output for people: figures.

pub mod plot;
