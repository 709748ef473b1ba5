//! Every dataset's and sensor's defaults, in one place: the range image (size, FOV, row mode), the
//! cylindrical voxel grid and its bounds, LaserMix's pitch range and numbers of areas, PolarMix's
//! instance classes, and the ignore index of a class indexing. These are LaserMix's configs:
//! SemanticKITTI (HDL-64E) and other KITTI layouts, and nuScenes (32-beam); and the sensor presets
//! ([`SENSORS`]: beams, vertical FOV, range image width and ring order of the common spinning
//! LiDARs) that `--sensor` names and `--sensor auto` snaps a measured recording to.

use crate::core::kind::Kind;
use crate::geometry::range_image::{RangeSpec, RingOrder, Rows};
use crate::geometry::voxel::VoxelSpec;
use crate::input::labels::ClassIndexing;

/// The range image: 64×2048 at +3°/−25° by inclination for KITTI layouts, 32×1920 at +10°/−30°
/// by ring for nuScenes.
pub fn range(kind: Kind) -> RangeSpec {
    match kind {
        Kind::NuScenes => RangeSpec {
            height: 32,
            width: 1920,
            fov_up: 10.0,
            fov_down: -30.0,
            rows: Rows::Ring,
            ring_order: RingOrder::BottomFirst,
        },
        _ => RangeSpec {
            height: 64,
            width: 2048,
            fov_up: 3.0,
            fov_down: -25.0,
            rows: Rows::Inclination,
            ring_order: RingOrder::BottomFirst,
        },
    }
}

mod sensors;
pub use sensors::{beam_fov, beam_image, evenly, sensor, sensor_named, SensorPreset, SENSORS};

/// The cylindrical voxels: [240, 180, 20] over rho 0…50 m, phi −π…π, z −4…2 m (−5…3 m for
/// nuScenes), ignore votes only in all-ignore cells.
pub fn voxel(kind: Kind) -> VoxelSpec {
    let pi = std::f64::consts::PI;
    let (z_min, z_max) = if kind == Kind::NuScenes {
        (-5.0, 3.0)
    } else {
        (-4.0, 2.0)
    };
    VoxelSpec {
        grid: [240, 180, 20],
        min: [0.0, -pi, z_min],
        max: [50.0, pi, z_max],
        vote_ignore: false,
    }
}

/// LaserMix's inclination range (down, up) in degrees: SemanticKITTI −25…3°, nuScenes −30…10°.
pub fn pitch(kind: Kind) -> (f64, f64) {
    if kind == Kind::NuScenes {
        (-30.0, 10.0)
    } else {
        (-25.0, 3.0)
    }
}

/// The numbers of LaserMix areas drawn from: 2 to 6, the paper's main text (the reference configs
/// use 3–6 or 4–8).
pub const AREAS: [usize; 5] = [2, 3, 4, 5, 6];

/// PolarMix's rotate-pasted instance classes (class indices, 0 = ignore), the vehicles and humans:
/// SemanticKITTI classes 1–8; nuScenes bicycle, bus, car, construction vehicle, motorcycle,
/// pedestrian, trailer, truck.
pub fn polarmix_classes(kind: Kind) -> Vec<u8> {
    if kind == Kind::NuScenes {
        vec![2, 3, 4, 5, 6, 7, 9, 10]
    } else {
        (1..=8).collect()
    }
}

/// The index the ignore class gets under `indexing` for a label map of `classes` classes (ignore
/// not counted, [`crate::input::labels::LabelMap::num_classes`]): 0 for ignore0, C for mmdet3d (whose
/// classes are 0..C − 1).
pub fn ignore_index(indexing: ClassIndexing, classes: usize) -> u8 {
    match indexing {
        ClassIndexing::Ignore0 => 0,
        ClassIndexing::Mmdet3d => classes as u8,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn ignore_index_agrees_with_the_label_maps() {
        for map in [
            crate::input::labels::LabelMap::semantickitti(),
            crate::input::labels::LabelMap::nuscenes(),
        ] {
            for indexing in [ClassIndexing::Ignore0, ClassIndexing::Mmdet3d] {
                let want = map.index(0, indexing);
                assert_eq!(ignore_index(indexing, map.num_classes()), want);
            }
        }
        assert_eq!(ignore_index(ClassIndexing::Mmdet3d, 19), 19);
        assert_eq!(ignore_index(ClassIndexing::Mmdet3d, 16), 16);
    }
    #[test]
    fn sensor_presets_hold_the_datasheet_values() {
        let os1 = sensor("os1-64").unwrap();
        assert_eq!((os1.beams, os1.up, os1.down), (64, 22.5, -22.5));
        assert_eq!(os1.ring, RingOrder::TopFirst);
        assert_eq!(sensor("vlp16").unwrap().ring, RingOrder::BottomFirst);
        // VLP-16: 16 beams 2° apart, so the image spans ±16° and each row is 2°
        let r = sensor("vlp16").unwrap().range();
        assert_eq!((r.height, r.fov_up, r.fov_down), (16, 16.0, -16.0));
        // the HDL-64E's image is SemanticKITTI's
        let (h, k) = (sensor("hdl64").unwrap().range(), range(Kind::SemanticKitti));
        assert_eq!(h, k);
        // the sensors the issue of real LiDARs (24) names, each a preset
        for name in [
            "hdl64",
            "hdl32",
            "vlp16",
            "vlp16-hires",
            "vlp32",
            "os1-16-gen1",
            "os1-32-gen1",
            "os1-64-gen1",
            "os1-128-gen1",
            "os1-32",
            "os1-64",
            "os1-128",
            "os0-32",
            "os0-64",
            "os0-128",
            "os2-32",
            "os2-64",
            "os2-128",
            "pandar64",
            "pandar128",
            "xt32",
            "qt64",
            "rs32",
            "rs-ruby",
            "waymo-top",
        ] {
            assert!(sensor(name).is_some(), "{name}");
        }
    }
}
