//! The core types every layer shares, depending on nothing else in the crate: the columnar
//! [`scan::Scan`], the dataset [`kind::Kind`], the [`error`] types, the seeded [`rng`], the size
//! [`limits`], and [`atomic`] writes (temporary file and rename), which every writer uses.

pub mod atomic;
pub mod error;
pub mod kind;
pub mod limits;
pub mod rng;
pub mod scan;
