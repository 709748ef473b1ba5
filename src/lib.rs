//! lasermix prepares LiDAR segmentation datasets for semi-supervised training: it reads
//! SemanticKITTI, ScribbleKITTI, nuScenes-lidarseg and MCAP recordings, projects range images as
//! semantic-kitti-api does, voxelises as Cylinder3D does, splits, mixes LaserMix pairs and their
//! baselines, measures per-area class statistics, and scores predictions as the benchmarks do.
//!
//! The library is layered, each layer importing only those above it in this list:
//! [`core`] (the scan, the dataset kind, errors, the seeded generator, size limits, atomic
//! writes); [`geometry`] (angles, LaserMix's areas, the range image, the cylindrical voxels,
//! partitions); [`input`] (untrusted paths, formats, datasets, label maps, presets, sensors);
//! [`output`] (locks, output folders, shards and their one merge rule, the cache contract);
//! [`render`] (pictures of what it is given); and the verbs, which do not import one another:
//! [`convert`], [`split`], [`mix`], [`stats`], [`eval`], [`info`], [`synth`]. The items a user
//! needs most are re-exported here.
//!
//! Open a dataset, load a scan, and project and mix it:
//!
//! ```
//! use lasermix::{Dataset, LoadOptions, OpenOptions, PitchRange};
//!
//! let ds = Dataset::open("fixtures/semantickitti-tiny".as_ref(), &OpenOptions::default())?;
//! let a = ds.load(&ds.scans[0], LoadOptions::default())?.scan;
//! let b = ds.load(&ds.scans[1], LoadOptions::default())?.scan;
//!
//! // semantic-kitti-api's projection with SemanticKITTI's preset (64 × 2048, +3° / −25°)
//! let image = lasermix::project(&a, &lasermix::input::presets::range(ds.kind));
//! assert_eq!(image.point_pixel.len(), a.len());
//!
//! // LaserMix with 4 areas between +3° and −25°: output 1 takes areas 0 and 2 from A
//! let (one, two) = lasermix::lasermix(&a, &b, 4, PitchRange::SEMANTICKITTI);
//! assert_eq!(one.len() + two.len(), a.len() + b.len());
//! # Ok::<(), lasermix::Error>(())
//! ```
//!
//! A scan can also be made from its columns, and voxelised as Cylinder3D does:
//!
//! ```
//! use lasermix::{Kind, Scan};
//!
//! // two points: straight ahead, and 45° down
//! let scan = Scan::new(vec![10.0, 10.0], vec![0.0, 0.0], vec![0.0, -10.0], vec![0.5, 0.5])?;
//! let range = lasermix::input::presets::range(Kind::SemanticKitti);
//! let image = lasermix::project(&scan, &range);
//! assert_eq!(image.point_pixel[0], [6, 1024]);
//! assert_eq!(image.point_pixel[1][0], 63, "below the FOV: clamped into the last row");
//! let voxels = lasermix::input::presets::voxel(Kind::SemanticKitti);
//! let cells = lasermix::voxelize(&scan.x, &scan.y, &scan.z, None, &voxels);
//! assert_eq!(cells.point_cell[0], [47, 89, 12]);
//! // bounds [3, -4, -11, -18, -25]°: 0° is in the top area, -45° in the bottom one
//! assert_eq!(lasermix::areas(&scan, 4, lasermix::PitchRange::SEMANTICKITTI), vec![0, 3]);
//! # Ok::<(), lasermix::Error>(())
//! ```
//!
//! The `examples/` folder has whole programs: a range image of a dataset's scan, a LaserMix pair
//! written as KITTI files, scoring predictions, and reading a cache.

#![deny(missing_docs)]

pub mod core;
pub mod geometry;
pub mod input;
pub mod output;
pub mod render;

pub mod convert;
pub mod eval;
pub mod info;
pub mod mix;
pub mod split;
pub mod stats;
pub mod synth;

pub use crate::core::error::{Advice, Error, Reported, Result};
pub use crate::core::kind::Kind;
pub use crate::core::rng::Rng;
pub use crate::core::scan::Scan;
pub use crate::eval::score::{Confusion, Protocol, Scores};
pub use crate::geometry::areas::{areas, PitchRange};
pub use crate::geometry::range_image::{project, RangeImage, RangeSpec, Rows};
pub use crate::geometry::voxel::{voxelize, VoxelSpec, Voxels};
pub use crate::input::dataset::{Dataset, LoadOptions, Loaded, OpenOptions, ScanRef};
pub use crate::input::labels::LabelMap;
pub use crate::mix::lasermix::{lasermix, lasermix_grid};

pub use crate::mix::{mix_scans, MixSpec, Mixed, Picks, Strategy};
pub use crate::output::cache::reader::{Cache, CachedScan};
pub use crate::split::{sequential, uniform, Ratio, Split};
pub use crate::stats::{StatsSpec, Summary};
