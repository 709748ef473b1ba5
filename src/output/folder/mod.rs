//! Where a command writes: the output guard every writing command calls before it writes anything.
//!
//! [`check_disjoint`] refuses an output folder that equals, contains or lies inside one of the
//! command's inputs (symlinks resolved), so that no input is overwritten. [`prepare`] refuses a
//! non-empty output unless `overwrite` is given; with it, it removes lasermix's own previous
//! outputs there — as [`Layout`] defines them for each command — and refuses to remove anything
//! else, naming it. An empty or missing output is created, and checked once to be writable.
//! [`prepare_shard`] is the same for one shard of a run whose shards share the output: the other
//! shards' outputs are accepted, and `overwrite` removes only this shard's.
//! [`check_cache`] is `convert`'s variant: a cache of the same parameters is resumed, one of other
//! parameters is refused unless `overwrite`; it only checks, and [`ready_cache`] writes. Every
//! command checks everything it can before it calls [`prepare`] or [`ready_cache`], so a command
//! refused up front (exit 2) creates no output folder.
//!
//! The files, one job each: `layout.rs` (what each command's output folder may hold),
//! `disjoint.rs` (outputs kept apart from inputs), `contents.rs` (what a folder holds, read
//! against a layout), `prepare.rs` (a whole run's folder), `locked.rs` (a folder readied under its
//! writers' locks), `shards.rs` (a folder the shards of a
//! run share, and their merge) and `cache.rs` (`convert`'s cache).

mod cache;
mod contents;
mod disjoint;
mod layout;
mod locked;
mod prepare;
mod shards;

pub use cache::{check_cache, ready_cache, ShardFiles};
pub use disjoint::{check_disjoint, resolve};
pub use layout::{Layout, EVAL, MIX, PREDICTIONS, SPLIT, STATS, SYNTH};
pub use locked::{lock_out, ready_locked};
pub use prepare::{check, prepare};
pub use shards::{check_merge, check_shard, prepare_merge, prepare_shard, prepare_shard_files};
