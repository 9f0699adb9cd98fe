//! The study engine: a robustness study from a study file ([`study`]), run whole or as one shard
//! of N into a campaign folder that survives being killed ([`runner`], [`shard`]), and the merge
//! that checks and summarises the folders of all shards ([`merge`]). See `docs/campaign.md`.

pub mod merge;
pub mod runner;
pub mod shard;
pub mod study;
