//! Output for people: figures ([`plot`]) and the text of `marths bench` and `marths realtime`
//! ([`bench`], rendered from the commands' data with templates).

pub mod bench;
pub mod plot;
