//! The cache that `convert` writes and `mix --cache` (and the coming `stats` and `eval`) read:
//! one folder of `.npy` arrays per scan under `scans/`, a `manifest.json` of the parameters, scans
//! and classes. The contract (names, dtypes, shapes) is docs/cache-format.md; [`writer`] writes it,
//! [`reader`] reads it back, [`manifest`] holds what both agree on, [`lock`](crate::output::lock) keeps two writers
//! apart, [`sources`] stamps the inputs so that a rerun redoes the scans whose inputs changed, and
//! [`describe`] says what a cache holds (`lasermix info CACHE`).

pub mod describe;
pub mod files;
pub mod manifest;
pub mod reader;
pub mod sources;
pub mod writer;
