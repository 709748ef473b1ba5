//! The output side: the writers' [`lock`], the rules of an output folder ([`folder`]: what may be
//! replaced, what lies inside, how shards share it), the [`shard`] a process runs, the one [`merge`] rule of shard sets, the
//! [`unfinished`] scans every reader refuses, and the [`cache`] contract (file names, writer, reader, manifest) that `convert` writes and the other
//! commands read. Imports [`crate::core`], [`crate::geometry`] and [`crate::input`].

pub mod cache;
pub mod folder;
pub mod lock;
pub mod merge;
pub mod shard;
pub mod unfinished;
