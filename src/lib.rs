//! lasermix: prepares LiDAR segmentation datasets for semi-supervised training.
//!
//! The pipeline reads top to bottom as data flows: [`dataset`] lists and loads scans through the
//! readers in [`formats`]; [`project`] and [`voxel`] turn one scan into a range image and a
//! cylindrical voxel grid, which [`convert`] caches; [`split`] chooses labeled scans; [`mix`] makes
//! LaserMix pairs and its baselines; [`synth`] generates realistic scenes for tests and demos.

pub mod atomic;
pub mod cli;
pub mod convert;
pub mod dataset;
pub mod error;
pub mod fastmath;
pub mod formats;
pub mod info;
pub mod labels;
pub mod lists;
pub mod mix;
pub mod npy;
pub mod preview;
pub mod project;
pub mod rng;
pub mod scan;
pub mod split;
pub mod subsets;
pub mod synth;
pub mod voxel;
pub mod yaml;

pub use error::{Error, Result};
