//! The sensor presets: the spinning LiDARs of public datasets and fleets as their makers' datasheets
//! and drivers describe them (beams, the beams' elevations, columns, ring order), each with its
//! source. `--sensor NAME` names one; `--sensor auto` snaps a measured recording to one
//! ([`crate::input::sensor::snap`]).

use crate::geometry::range_image::{RangeSpec, RingOrder, Rows};

/// A spinning LiDAR as its manufacturer's datasheet describes it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SensorPreset {
    /// the `--sensor` name, e.g. `os1-64`
    pub name: &'static str,
    /// the model, as its maker names it
    pub model: &'static str,
    /// the number of beams (the range image's rows)
    pub beams: usize,
    /// the elevation of the top and the bottom beam in degrees (the datasheet's vertical FOV)
    pub up: f64,
    /// the elevation of the bottom beam in degrees (negative below the horizontal)
    pub down: f64,
    /// the range image width (azimuth columns)
    pub width: usize,
    /// the column counts the sensor can be set to (Ouster's lidar modes), smallest first; `auto`
    /// takes the smallest that holds the measured points per beam
    pub widths: &'static [usize],
    /// how the ring column numbers the beams
    pub ring: RingOrder,
    /// the beams' elevations in degrees, top beam first, where the maker publishes them (None:
    /// evenly spaced from `up` to `down`)
    pub elevations: Option<&'static [f64]>,
    /// where the values come from
    pub source: &'static str,
    /// the projection's FOV when it is not the beams' FOV widened by half a beam spacing
    fov: Option<(f64, f64)>,
}

const OUSTER_WIDTHS: &[usize] = &[512, 1024, 2048];

/// A preset whose ring column numbers the beams `ring`, of one column count.
#[allow(clippy::too_many_arguments)]
const fn spinning(
    name: &'static str,
    model: &'static str,
    beams: usize,
    (up, down): (f64, f64),
    width: usize,
    ring: RingOrder,
    elevations: Option<&'static [f64]>,
    source: &'static str,
) -> SensorPreset {
    SensorPreset {
        name,
        model,
        beams,
        up,
        down,
        width,
        widths: &[],
        ring,
        elevations,
        source,
        fov: None,
    }
}

/// An Ouster sensor: evenly spaced beams, ring 0 at the top, lidar modes 512, 1024 and 2048 columns.
const fn ouster(
    name: &'static str,
    model: &'static str,
    beams: usize,
    half_fov: f64,
    source: &'static str,
) -> SensorPreset {
    SensorPreset {
        widths: OUSTER_WIDTHS,
        ..spinning(
            name,
            model,
            beams,
            (half_fov, -half_fov),
            2048,
            RingOrder::TopFirst,
            None,
            source,
        )
    }
}

const OS_GEN1: &str =
    "Ouster OS1 gen 1 datasheet: vertical FOV 33.2° (+16.6° to -16.6°); the Ouster \
                       SDK's gen1_altitude_angles (ouster_client/src/sensor_info.cpp): 16.611° to \
                       -16.611°, 0.527° apart";
const OS1_REV6: &str =
    "Ouster OS1 datasheet: vertical FOV 45° (+22.5° to -22.5°), uniform spacing (real \
                        rev 6 units' metadata in ouster-sdk's tests measure about +21° / -21.8°)";
const OS0_REV6: &str =
    "Ouster OS0 datasheet: vertical FOV 90° (+45° to -45°), uniform spacing (ouster-sdk's \
                        sample OS-0-32-U1 metadata: +43.88° to -45.4°)";
const OS2_REV6: &str =
    "Ouster OS2 datasheet: vertical FOV 22.5° (+11.25° to -11.25°), uniform spacing \
                        (ouster-sdk's sample OS-2-128-U1 metadata: +10.76° to -11.09°)";

/// Hesai Pandar64: HesaiLidar_General_ROS's built-in elevation table (`pandarGeneral_elev_angle_map`,
/// used without a correction file), channel 1 (the top) first.
const PANDAR64: [f64; 64] = [
    14.882, 11.032, 8.059, 5.057, 3.04, 2.028, 1.86, 1.688, 1.522, 1.351, 1.184, 1.013, 0.846,
    0.675, 0.508, 0.337, 0.169, 0.0, -0.169, -0.337, -0.508, -0.675, -0.845, -1.013, -1.184,
    -1.351, -1.522, -1.688, -1.86, -2.028, -2.198, -2.365, -2.536, -2.7, -2.873, -3.04, -3.21,
    -3.375, -3.548, -3.712, -3.884, -4.05, -4.221, -4.385, -4.558, -4.72, -4.892, -5.057, -5.229,
    -5.391, -5.565, -5.726, -5.898, -6.061, -7.063, -8.059, -9.06, -9.885, -11.032, -12.006,
    -12.974, -13.93, -18.889, -24.897,
];

/// Hesai Pandar128E3X: HesaiLidar_SDK_2.0's `Pandar128E3X_Angle Correction File.csv`, channel 1
/// (the top) first.
const PANDAR128: [f64; 128] = [
    14.436, 13.535, 13.081786, 12.624, 12.165246, 11.702, 11.238522, 10.771, 10.305007, 9.83,
    9.356123, 8.88, 8.401321, 7.921, 7.43808, 6.952581, 6.466905, 5.977753, 5.487, 4.995801, 4.501,
    4.007293, 3.509, 3.012822, 2.512, 2.013, 1.885, 1.761, 1.637, 1.511, 1.385875, 1.2582, 1.13,
    1.008459, 0.88, 0.756, 0.63, 0.505, 0.378591, 0.251, 0.124, -0.00015, -0.129, -0.2541, -0.38,
    -0.5061259, -0.63235, -0.7597898, -0.8872418, -1.012168, -1.141, -1.2662, -1.393, -1.519337,
    -1.646275, -1.773301, -1.900587, -2.026912, -2.155, -2.2815, -2.409, -2.534932, -2.662501,
    -2.789024, -2.916055, -3.043698, -3.172, -3.299, -3.425, -3.552222, -3.680335, -3.806265,
    -3.932954, -4.06183, -4.19, -4.318, -4.444, -4.570508, -4.699079, -4.824327, -4.950584,
    -5.080608, -5.209, -5.336, -5.463, -5.589088, -5.718031, -5.842508, -5.968246, -6.099661,
    -6.607262, -7.117295, -7.624327, -8.133802, -8.639587, -9.149, -9.652353, -10.16, -10.665443,
    -11.17, -11.671568, -12.174, -12.673194, -13.173, -13.669682, -14.166, -14.660411, -15.154,
    -15.644783, -16.135, -16.622221, -17.106088, -17.592171, -18.071976, -18.54765, -19.029597,
    -19.50071, -19.978461, -20.44479, -20.918108, -21.37943, -21.848107, -22.30422, -22.768055,
    -23.21878, -23.677577, -24.12274, -25.01577,
];

/// Hesai PandarQT64: HesaiLidar_General_ROS's `config/PandarQT.csv` (= the SDK's built-in
/// `pandarQT_elev_angle_map`), sorted top first (its channel 1 is the bottom beam).
const QT64: [f64; 64] = [
    52.133, 49.795, 47.587, 45.487, 43.475, 41.537, 39.662, 37.84, 36.064, 34.328, 32.627, 30.957,
    29.315, 27.697, 26.101, 24.524, 22.959, 21.415, 19.885, 18.368, 16.861, 15.365, 13.877, 12.397,
    10.923, 9.456, 7.993, 6.534, 5.079, 3.626, 2.175, 0.725, -0.725, -2.175, -3.626, -5.079,
    -6.535, -7.994, -9.457, -10.925, -12.399, -13.88, -15.368, -16.865, -18.372, -19.889, -21.42,
    -22.964, -24.517, -26.094, -27.69, -29.308, -30.95, -32.619, -34.32, -36.055, -37.831, -39.653,
    -41.528, -43.465, -45.477, -47.577, -49.785, -52.121,
];

/// RoboSense RS-LiDAR-32: the one table RoboSense publishes in a driver, a unit's calibration
/// (ros_rslidar `rslidar_pointcloud/data/rs_lidar_32/angle.csv`), sorted top first; the user
/// guide gives the FOV (+15° to -25°, non-uniform) and the nominal angles only as a figure.
const RS32: [f64; 32] = [
    15.0167, 10.2983, 7.0176, 4.6136, 3.2973, 2.2794, 1.6849, 1.2972, 1.0, 0.7028, 0.2972, -0.0179,
    -0.333, -0.667, -1.0179, -1.333, -1.6312, -1.9821, -2.2794, -2.667, -3.0179, -3.2973, -3.6492,
    -4.0534, -4.3864, -4.6492, -5.407, -6.4063, -7.91, -10.2637, -14.638, -25.0,
];

/// Velodyne VLP-32C (Ultra Puck): velodyne_pointcloud's `params/VeloView-VLP-32C.yaml` (radians
/// there), sorted top first: dense around the horizon, 0.33° apart from −4.667° to +1.667°.
const VLP32C: [f64; 32] = [
    15.0, 10.333, 7.0, 4.667, 3.333, 2.333, 1.667, 1.333, 1.0, 0.667, 0.333, 0.0, -0.333, -0.667,
    -1.0, -1.333, -1.667, -2.0, -2.333, -2.667, -3.0, -3.333, -3.667, -4.0, -4.667, -5.333, -6.148,
    -7.254, -8.843, -11.31, -15.639, -25.0,
];

/// The sensor presets. Ring order: Velodyne's driver (velodyne_pointcloud) numbers the beams from
/// the bottom (ring 0 is the lowest beam), as RoboSense's rs_driver does; Ouster's ring is the
/// beam's row in the sensor's image, 0 at the top; Hesai's drivers (HesaiLidar_General_ROS,
/// Nebula) set the ring to the channel index, channel 1 first: the top beam, but the bottom one on
/// the QT64.
pub const SENSORS: &[SensorPreset] = &[
    SensorPreset {
        widths: &[2048],
        // the range image is semantic-kitti-api's for SemanticKITTI (64×2048, +3°/−25°), whose
        // real scans reach past the datasheet's +2° (99.5th inclination percentile +2.83°)
        fov: Some((3.0, -25.0)),
        ..spinning(
            "hdl64",
            "Velodyne HDL-64E",
            64,
            (2.0, -24.9),
            2048,
            RingOrder::BottomFirst,
            None,
            "Velodyne HDL-64E S2/S3 datasheet: 64 lasers, vertical FOV +2.0° to -24.9°",
        )
    },
    spinning(
        "hdl32",
        "Velodyne HDL-32E",
        32,
        (10.67, -30.67),
        1920,
        RingOrder::BottomFirst,
        None,
        "Velodyne HDL-32E datasheet: 32 lasers, +10.67° to -30.67°, 1.33° apart; width 1920 as \
         the nuScenes preset (nuScenes' sensor is an HDL-32E)",
    ),
    spinning(
        "vlp16",
        "Velodyne VLP-16",
        16,
        (15.0, -15.0),
        1800,
        RingOrder::BottomFirst,
        None,
        "Velodyne VLP-16 (Puck) datasheet: 16 lasers, +15° to -15°, 2° apart; 0.2° at 10 Hz",
    ),
    spinning(
        "vlp16-hires",
        "Velodyne Puck Hi-Res",
        16,
        (10.0, -10.0),
        1800,
        RingOrder::BottomFirst,
        None,
        "Velodyne Puck Hi-Res datasheet: 16 lasers, +10° to -10°, 1.33° apart; 0.2° at 10 Hz",
    ),
    spinning(
        "vlp32",
        "Velodyne VLP-32C",
        32,
        (15.0, -25.0),
        1800,
        RingOrder::BottomFirst,
        Some(&VLP32C),
        "Velodyne VLP-32C: velodyne_pointcloud params/VeloView-VLP-32C.yaml (the same in Nebula's \
         VLP32.yaml); 0.2° at 10 Hz",
    ),
    ouster("os1-16-gen1", "Ouster OS1-16 (gen 1)", 16, 16.611, OS_GEN1),
    ouster("os1-32-gen1", "Ouster OS1-32 (gen 1)", 32, 16.611, OS_GEN1),
    ouster("os1-64-gen1", "Ouster OS1-64 (gen 1)", 64, 16.611, OS_GEN1),
    ouster("os1-128-gen1", "Ouster OS1-128 (gen 1)", 128, 16.611, OS_GEN1),
    ouster("os1-32", "Ouster OS1-32 (rev 6)", 32, 22.5, OS1_REV6),
    ouster("os1-64", "Ouster OS1-64 (rev 6)", 64, 22.5, OS1_REV6),
    ouster("os1-128", "Ouster OS1-128 (rev 6)", 128, 22.5, OS1_REV6),
    ouster("os0-32", "Ouster OS0-32", 32, 45.0, OS0_REV6),
    ouster("os0-64", "Ouster OS0-64", 64, 45.0, OS0_REV6),
    ouster("os0-128", "Ouster OS0-128", 128, 45.0, OS0_REV6),
    ouster("os2-32", "Ouster OS2-32", 32, 11.25, OS2_REV6),
    ouster("os2-64", "Ouster OS2-64", 64, 11.25, OS2_REV6),
    ouster("os2-128", "Ouster OS2-128", 128, 11.25, OS2_REV6),
    spinning(
        "pandar64",
        "Hesai Pandar64",
        64,
        (14.882, -24.897),
        1800,
        RingOrder::TopFirst,
        Some(&PANDAR64),
        "Hesai Pandar64: HesaiLidar_General_ROS pandarGeneral_internal.cc default elevations \
         (+15° to -25° in Nebula's sensor constants); 0.2° at 10 Hz",
    ),
    spinning(
        "pandar128",
        "Hesai Pandar128E3X",
        128,
        (14.436, -25.01577),
        1800,
        RingOrder::TopFirst,
        Some(&PANDAR128),
        "Hesai Pandar128E3X: HesaiLidar_SDK_2.0 correction/angle_correction/Pandar128E3X_Angle \
         Correction File.csv; 0.2° at 10 Hz",
    ),
    spinning(
        "xt32",
        "Hesai PandarXT-32",
        32,
        (15.0, -16.0),
        2000,
        RingOrder::TopFirst,
        None,
        "Hesai PandarXT-32: HesaiLidar_General_ROS config/PandarXT-32.csv, +15° to -16°, 1° apart; \
         0.18° at 10 Hz (Nebula's PandarXT32 constants)",
    ),
    spinning(
        "qt64",
        "Hesai PandarQT64",
        64,
        (52.133, -52.121),
        600,
        RingOrder::BottomFirst,
        Some(&QT64),
        "Hesai PandarQT64: HesaiLidar_General_ROS config/PandarQT.csv, channel 1 the bottom beam; \
         0.6° at 10 Hz (Nebula's PandarQT64 constants)",
    ),
    spinning(
        "rs32",
        "RoboSense RS-LiDAR-32",
        32,
        (15.0167, -25.0),
        1800,
        RingOrder::BottomFirst,
        Some(&RS32),
        "RoboSense RS-LiDAR-32 user guide §9 (+15° to -25°, non-uniform); elevations of the unit \
         calibration in ros_rslidar's data/rs_lidar_32/angle.csv; rs_driver: 1801 blocks at 10 Hz, \
         ring 0 the lowest beam",
    ),
    spinning(
        "rs-ruby",
        "RoboSense RS-Ruby",
        128,
        (15.0, -25.0),
        1800,
        RingOrder::BottomFirst,
        None,
        "RoboSense RS-Ruby (Plus) user manual §6.1: 128 channels, +15° to -25° (its per-channel \
         angles only as a figure: evenly spaced here); rs_driver: 1800 blocks at 10 Hz, ring 0 the \
         lowest beam",
    ),
    spinning(
        "waymo-top",
        "Waymo Open Dataset top LiDAR",
        64,
        (2.4, -17.6),
        2650,
        RingOrder::TopFirst,
        None,
        "Waymo Open Dataset (Sun et al., CVPR 2020): top LiDAR, 64 beams, vertical FOV +2.4° to \
         -17.6° (each segment's calibration gives its beam inclinations: evenly spaced here); its \
         range images are 64×2650, row 0 at the top",
    ),
];

/// The preset named `name` exactly (`os1-64`, …), as outputs record it.
pub fn sensor(name: &str) -> Option<&'static SensorPreset> {
    SENSORS.iter().find(|s| s.name == name)
}

/// The preset a person means by `spelling`: its name or its model, in any case, with or without
/// the maker and the dashes, spaces, dots and brackets (`VLP-32C`, `vlp32`, `Ouster OS1-64 gen 1`,
/// `hdl-64e`, `Pandar XT-32`). No two presets share a spelling (a unit test holds them apart).
pub fn sensor_named(spelling: &str) -> Option<&'static SensorPreset> {
    let want = spelling_key(spelling);
    if want.is_empty() {
        return None;
    }
    SENSORS.iter().find(|s| spellings(s).contains(&want))
}

/// Lower-case letters and digits only.
fn spelling_key(s: &str) -> String {
    s.chars()
        .filter(char::is_ascii_alphanumeric)
        .map(|c| c.to_ascii_lowercase())
        .collect()
}

/// The keys that name `s`: its name, its model, and its model without the maker (the model's
/// first word). A model's bracket stays (`OS1-64 (gen 1)` is not `os1-64`, the rev 6).
fn spellings(s: &SensorPreset) -> Vec<String> {
    let mut keys = vec![spelling_key(s.name), spelling_key(s.model)];
    if let Some((_, rest)) = s.model.split_once(' ') {
        keys.push(spelling_key(rest));
    }
    keys.sort();
    keys.dedup();
    keys
}

/// The projection FOV (up, down) of `beams` beams from `up` to `down` degrees: widened by half a
/// mean beam spacing on both sides, so that H rows of FOV/H hold one evenly spaced beam each, at
/// the row's middle.
pub fn beam_fov(beams: usize, up: f64, down: f64) -> (f64, f64) {
    let half = if beams > 1 {
        0.5 * (up - down) / (beams - 1) as f64
    } else {
        0.5
    };
    (up + half, down - half)
}

/// The range image of a sensor: one row per beam over `fov` (up, down), by inclination.
pub fn beam_image(beams: usize, width: usize, fov: (f64, f64), ring_order: RingOrder) -> RangeSpec {
    RangeSpec {
        height: beams,
        width,
        fov_up: fov.0,
        fov_down: fov.1,
        rows: Rows::Inclination,
        ring_order,
    }
}

impl SensorPreset {
    /// The range image of the sensor: one row per beam over [`Self::fov`], by inclination.
    pub fn range(&self) -> RangeSpec {
        beam_image(self.beams, self.width, self.fov(), self.ring)
    }
    /// The projection's vertical FOV (up, down) in degrees.
    pub fn fov(&self) -> (f64, f64) {
        self.fov
            .unwrap_or_else(|| beam_fov(self.beams, self.up, self.down))
    }
    /// The column counts `auto` chooses from: the sensor's modes, or its one width.
    pub fn column_modes(&self) -> &[usize] {
        if self.widths.is_empty() {
            std::slice::from_ref(&self.width)
        } else {
            self.widths
        }
    }
    /// The beams' elevations in degrees, top beam first: the maker's table, or evenly spaced.
    pub fn beam_elevations(&self) -> Vec<f64> {
        match self.elevations {
            Some(e) => e.to_vec(),
            None => evenly(self.beams, self.up, self.down),
        }
    }
}

/// `beams` elevations evenly spaced from `up` to `down`, top first.
pub fn evenly(beams: usize, up: f64, down: f64) -> Vec<f64> {
    (0..beams)
        .map(|i| up - (up - down) * i as f64 / (beams - 1).max(1) as f64)
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn presets_are_consistent_with_their_tables() {
        let mut names = std::collections::BTreeSet::new();
        for s in SENSORS {
            assert!(names.insert(s.name), "{} twice", s.name);
            assert!(s.up > s.down && s.beams >= 2, "{}", s.name);
            let e = s.beam_elevations();
            assert_eq!(e.len(), s.beams, "{}", s.name);
            assert_eq!((e[0], e[s.beams - 1]), (s.up, s.down), "{}: ends", s.name);
            assert!(e.windows(2).all(|w| w[0] > w[1]), "{}: top first", s.name);
            assert!(s.column_modes().contains(&s.width), "{}", s.name);
            assert!(!s.source.is_empty());
        }
    }
    #[test]
    fn every_spelling_names_one_preset() {
        let mut seen = std::collections::BTreeMap::new();
        for s in SENSORS {
            assert_eq!(sensor_named(s.name).map(|p| p.name), Some(s.name));
            assert_eq!(sensor_named(s.model).map(|p| p.name), Some(s.name));
            for k in spellings(s) {
                if let Some(other) = seen.insert(k.clone(), s.name) {
                    panic!("{k:?} names both {other} and {}", s.name);
                }
            }
        }
        for (spelling, name) in [
            ("VLP-32C", "vlp32"),
            ("hdl-64e", "hdl64"),
            ("HDL64E", "hdl64"),
            ("Ouster OS1-64 gen 1", "os1-64-gen1"),
            ("os1_64_gen1", "os1-64-gen1"),
            ("OS1-64", "os1-64"),
            ("Pandar XT-32", "xt32"),
            ("OS1-64 (rev 6)", "os1-64"),
            ("RS-LiDAR-32", "rs32"),
            ("Puck Hi-Res", "vlp16-hires"),
        ] {
            assert_eq!(
                sensor_named(spelling).map(|p| p.name),
                Some(name),
                "{spelling}"
            );
        }
        for spelling in ["", "-", "os1", "vlp", "64", "velodyne", "ouster"] {
            assert!(sensor_named(spelling).is_none(), "{spelling:?}");
        }
    }
}
