//! Sensor definitions read from a file (`--sensor FILE`): lasermix's own small YAML or JSON
//! definition, or the sensor metadata JSON that Ouster sensors and their recordings ship with
//! (`beam_altitude_angles`, `lidar_mode`). The raw file is parsed into [`RawDef`] or
//! [`RawOuster`], then checked into a [`SensorDef`].

use crate::core::error::{Error, Result};
use crate::geometry::range_image::RingOrder;
use serde::Deserialize;
use std::path::Path;

/// A sensor file's largest size: 1 MiB (Ouster's metadata is about 20 KB).
pub const MAX_SENSOR_FILE_BYTES: u64 = 1 << 20;
/// The most beams a definition may give.
pub const MAX_BEAMS: usize = 1024;

/// A sensor as a file defines it, checked.
#[derive(Clone, Debug, PartialEq)]
pub struct SensorDef {
    /// its name, as outputs record it (`measured` and the presets' names are refused)
    pub name: String,
    /// every beam's elevation in degrees, top beam first, strictly decreasing
    pub elevations: Vec<f64>,
    /// range image columns
    pub width: usize,
    /// how the ring column numbers the beams (the file's `ring`; top first for Ouster metadata)
    pub ring_order: RingOrder,
    /// missing returns come as points at the origin (Ouster's organised clouds)
    pub origin_returns: bool,
}

/// lasermix's definition: `beams` with `fov_deg: [up, down]` (evenly spaced) or `elevations_deg`
/// (top first), `width`, `ring: top-first | bottom-first`.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawDef {
    name: String,
    beams: Option<usize>,
    elevations_deg: Option<Vec<f64>>,
    fov_deg: Option<[f64; 2]>,
    width: usize,
    ring: String,
    #[serde(default)]
    origin_returns: bool,
}

/// The fields lasermix reads of Ouster's metadata, in the flat (firmware ≤ 2.x) or the nested
/// (`beam_intrinsics`, `config_params`, `sensor_info`) layout.
#[derive(Deserialize)]
struct RawOuster {
    beam_altitude_angles: Option<Vec<f64>>,
    lidar_mode: Option<String>,
    prod_line: Option<String>,
    beam_intrinsics: Option<Box<RawOuster>>,
    config_params: Option<Box<RawOuster>>,
    sensor_info: Option<Box<RawOuster>>,
}

impl RawOuster {
    fn pick<T: Clone>(&self, f: &dyn Fn(&RawOuster) -> Option<T>) -> Option<T> {
        f(self).or_else(|| {
            [
                &self.beam_intrinsics,
                &self.config_params,
                &self.sensor_info,
            ]
            .into_iter()
            .flatten()
            .find_map(|r| f(r))
        })
    }
}

/// Reads and checks the sensor definition at `path`.
pub fn read(path: &Path) -> Result<SensorDef> {
    let bytes =
        crate::input::formats::read_regular(path, MAX_SENSOR_FILE_BYTES, "sensor definition")?;
    let text = std::str::from_utf8(&bytes)
        .map_err(|_| Error::invalid(path, "a sensor definition is UTF-8 text (YAML or JSON)"))?;
    let bad = |m: String| Error::invalid(path, m);
    // Ouster's metadata is recognised by its beam angles
    if text.contains("beam_altitude_angles") {
        let raw: RawOuster = serde_json::from_str(text)
            .map_err(|e| bad(format!("not Ouster sensor metadata JSON: {e}")))?;
        let elevations = raw
            .pick(&|r| r.beam_altitude_angles.clone())
            .ok_or_else(|| bad("beam_altitude_angles is not a list of numbers".into()))?;
        let mode = raw.pick(&|r| r.lidar_mode.clone()).unwrap_or_default();
        let width = mode
            .split_once('x')
            .and_then(|(w, _)| w.parse::<usize>().ok())
            .ok_or_else(|| {
                bad(format!(
                    "lidar_mode {mode:?} is not COLUMNSxRATE (e.g. 2048x10)"
                ))
            })?;
        let name = raw
            .pick(&|r| r.prod_line.clone())
            .map_or("ouster".to_string(), |p| p.to_lowercase());
        return check(path, name, elevations, width, RingOrder::TopFirst, true);
    }
    let raw: RawDef = serde_norway::from_str(text).map_err(|e| {
        bad(format!(
            "not a sensor definition ({e}); expected name, beams with fov_deg: [up, down] or \
             elevations_deg (top first), width, ring: top-first|bottom-first"
        ))
    })?;
    let ring = match raw.ring.as_str() {
        "top-first" => RingOrder::TopFirst,
        "bottom-first" => RingOrder::BottomFirst,
        other => {
            return Err(bad(format!(
                "ring {other:?} is neither top-first nor bottom-first"
            )))
        }
    };
    let elevations = match (raw.elevations_deg, raw.fov_deg, raw.beams) {
        (Some(e), None, b) if b.is_none_or(|b| b == e.len()) => e,
        (Some(e), None, Some(b)) => {
            return Err(bad(format!(
                "beams {b} but elevations_deg lists {}",
                e.len()
            )))
        }
        (None, Some([up, down]), Some(b)) if (2..=MAX_BEAMS).contains(&b) => {
            crate::input::presets::evenly(b, up, down)
        }
        (None, Some(_), _) => return Err(bad(format!("fov_deg needs beams, 2 to {MAX_BEAMS}"))),
        _ => {
            return Err(bad(
                "give either elevations_deg (top first) or fov_deg: [up, down] with beams".into(),
            ))
        }
    };
    check(
        path,
        raw.name,
        elevations,
        raw.width,
        ring,
        raw.origin_returns,
    )
}

fn check(
    path: &Path,
    name: String,
    elevations: Vec<f64>,
    width: usize,
    ring_order: RingOrder,
    origin_returns: bool,
) -> Result<SensorDef> {
    let bad = |m: String| Err(Error::invalid(path, m));
    if name.is_empty()
        || name.len() > 64
        || name == "measured"
        || crate::input::presets::sensor(&name).is_some()
    {
        return bad(format!(
            "name {name:?}: give 1 to 64 characters, not a preset's name nor \"measured\""
        ));
    }
    if !(2..=MAX_BEAMS).contains(&elevations.len()) {
        return bad(format!(
            "{} beams: a sensor has 2 to {MAX_BEAMS}",
            elevations.len()
        ));
    }
    if let Some(e) = elevations.iter().find(|e| !(-90.0..=90.0).contains(*e)) {
        return bad(format!("elevation {e}° is not within -90° to 90°"));
    }
    if let Some(w) = elevations.windows(2).find(|w| w[0] <= w[1]) {
        return bad(format!(
            "elevations must fall from the top beam to the bottom one ({}° then {}°)",
            w[0], w[1]
        ));
    }
    if !(1..=crate::core::limits::MAX_SIDE).contains(&width) {
        return bad(format!(
            "width {width}: 1 to {} columns",
            crate::core::limits::MAX_SIDE
        ));
    }
    Ok(SensorDef {
        name,
        elevations,
        width,
        ring_order,
        origin_returns,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    fn write(text: &str) -> (tempfile::TempDir, std::path::PathBuf) {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("sensor.yaml");
        std::fs::write(&p, text).unwrap();
        (d, p)
    }
    #[test]
    fn definitions_and_ouster_metadata_are_read_and_checked() {
        let (_d, p) =
            write("name: lab48\nbeams: 48\nfov_deg: [12, -35]\nwidth: 1024\nring: bottom-first\n");
        let s = read(&p).unwrap();
        assert_eq!((s.elevations.len(), s.width), (48, 1024));
        assert_eq!((s.elevations[0], s.elevations[47]), (12.0, -35.0));
        assert_eq!(s.ring_order, RingOrder::BottomFirst);
        // Ouster's nested metadata (firmware 2.x and later)
        let angles: Vec<String> = (0..64)
            .map(|i| format!("{}", 16.611 - 0.527 * i as f64))
            .collect();
        let meta = format!(
            r#"{{"beam_intrinsics": {{"beam_altitude_angles": [{}]}}, "config_params": {{"lidar_mode": "1024x10"}}, "sensor_info": {{"prod_line": "OS-1-64"}}}}"#,
            angles.join(",")
        );
        let (_d, p) = write(&meta);
        let s = read(&p).unwrap();
        assert_eq!(
            (s.name.as_str(), s.width, s.elevations.len()),
            ("os-1-64", 1024, 64)
        );
        assert!(s.origin_returns && s.ring_order == RingOrder::TopFirst);
        for (text, needle) in [
            (
                "name: x\nbeams: 2\nfov_deg: [1, 2]\nwidth: 8\nring: top-first\n",
                "must fall",
            ),
            (
                "name: x\nelevations_deg: [1]\nwidth: 8\nring: top-first\n",
                "1 beams",
            ),
            (
                "name: x\nbeams: 4\nfov_deg: [1, -2]\nwidth: 0\nring: top-first\n",
                "width 0",
            ),
            (
                "name: x\nbeams: 4\nfov_deg: [1, -2]\nwidth: 8\nring: up\n",
                "neither",
            ),
            (
                "name: os1-64\nbeams: 4\nfov_deg: [1, -2]\nwidth: 8\nring: top-first\n",
                "preset",
            ),
            ("name: x\nbeams: 4\nwidth: 8\nring: top-first\n", "either"),
            (
                "name: x\nbeams: 4\nfov_deg: [1, -2]\nwidth: 8\nring: top-first\nrows: 3\n",
                "unknown field",
            ),
            (
                r#"{"beam_altitude_angles": [1, 0], "lidar_mode": "fast"}"#,
                "lidar_mode",
            ),
        ] {
            let (_d, p) = write(text);
            let e = read(&p).unwrap_err().to_string();
            assert!(
                e.contains(needle) && e.contains("sensor.yaml"),
                "{text}: {e}"
            );
        }
    }
}
