//! lasermix: prepares LiDAR segmentation datasets for semi-supervised training.
//!
//! The pipeline reads top to bottom as data flows: [`dataset`] lists and loads scans through the
//! readers in [`formats`]; [`geometry`] holds every per-point rule (angles, LaserMix's areas, the
//! range image, the cylindrical voxels) under the defaults of [`presets`]; [`convert`] caches range
//! images and voxels; [`split`] chooses labeled scans; [`mix`] makes LaserMix pairs and its
//! baselines; [`stats`] measures the per-area class distribution and the spatial prior of a
//! partition; [`render`] draws range-view pictures and charts; [`synth`] generates realistic scenes for tests
//! and demos.
//!
//! ```
//! use lasermix::core::kind::Kind;
//! use lasermix::core::scan::Scan;
//!
//! // a scan of two points: straight ahead, and 45° down
//! let scan = Scan { x: vec![10.0, 10.0], y: vec![0.0, 0.0], z: vec![0.0, -10.0], intensity: vec![0.5, 0.5], ..Default::default() };
//! // semantic-kitti-api's projection with SemanticKITTI's preset (64×2048, +3°/−25°)
//! let range = lasermix::input::presets::range(Kind::SemanticKitti);
//! let image = lasermix::geometry::range_image::project(&scan, &range);
//! assert_eq!(image.point_pixel[0], [6, 1024]);
//! assert_eq!(image.point_pixel[1][0], 63, "below the FOV: clamped into the last row");
//! // Cylinder3D's cell of each point on [240, 180, 20]
//! let voxels = lasermix::input::presets::voxel(Kind::SemanticKitti);
//! let cells = lasermix::geometry::voxel::voxelize(&scan.x, &scan.y, &scan.z, None, &voxels);
//! assert_eq!(cells.point_cell[0], [47, 89, 12]);
//! // LaserMix with 4 areas, bounds [3, -4, -11, -18, -25]°: 0° is in the top area, -45° in the bottom one
//! assert_eq!(lasermix::geometry::areas::areas(&scan, 4, lasermix::geometry::areas::PitchRange::SEMANTICKITTI), vec![0, 3]);
//! ```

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

pub use crate::core::error::{Error, Result};
