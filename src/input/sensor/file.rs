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
/// (`beam_intrinsics`, `config_params`, `sensor_info`) layout; the counts it also gives
/// (`data_format` / `lidar_data_format`, `beam_azimuth_angles`, `prod_line`) must agree.
#[derive(Deserialize)]
struct RawOuster {
    beam_altitude_angles: Option<Vec<f64>>,
    beam_azimuth_angles: Option<Vec<f64>>,
    lidar_mode: Option<String>,
    prod_line: Option<String>,
    data_format: Option<RawFormat>,
    lidar_data_format: Option<RawFormat>,
    beam_intrinsics: Option<Box<RawOuster>>,
    config_params: Option<Box<RawOuster>>,
    sensor_info: Option<Box<RawOuster>>,
}

/// Ouster's `data_format`: the image its packets fill.
#[derive(Clone, Deserialize)]
struct RawFormat {
    pixels_per_column: Option<usize>,
    columns_per_frame: Option<usize>,
}

/// The lidar modes Ouster sensors run in (columns × rotation rate in Hz), from Ouster's
/// software user manual, "lidar_mode".
const OUSTER_MODES: [&str; 6] = [
    "512x10", "512x20", "1024x10", "1024x20", "2048x10", "4096x5",
];

impl RawOuster {
    fn nested(&self) -> impl Iterator<Item = &RawOuster> {
        std::iter::once(self).chain(
            [
                &self.beam_intrinsics,
                &self.config_params,
                &self.sensor_info,
            ]
            .into_iter()
            .flatten()
            .map(|b| &**b),
        )
    }
    /// Every value the file gives of one field, in the flat layout then the nested ones.
    fn all<T: Clone>(&self, f: &dyn Fn(&RawOuster) -> Option<T>) -> Vec<T> {
        self.nested().filter_map(f).collect()
    }
    /// The one value of a field: a file that gives two different ones is refused.
    fn one<T: Clone + PartialEq>(
        &self,
        field: &str,
        f: &dyn Fn(&RawOuster) -> Option<T>,
    ) -> std::result::Result<Option<T>, String> {
        let all = self.all(f);
        match all.iter().skip(1).find(|v| **v != all[0]) {
            Some(_) => Err(format!("{field} is given twice, with different values")),
            None => Ok(all.into_iter().next()),
        }
    }
}

/// Ouster's metadata checked into a definition: the beams from `beam_altitude_angles`, the width
/// from `lidar_mode`, each count the file also gives equal to them.
fn ouster(path: &Path, text: &str) -> Result<SensorDef> {
    let bad = |m: String| Error::invalid(path, m);
    let raw: RawOuster = serde_json::from_str(text)
        .map_err(|e| bad(format!("not Ouster sensor metadata JSON: {e}")))?;
    let elevations = raw
        .one("beam_altitude_angles", &|r| r.beam_altitude_angles.clone())
        .map_err(bad)?
        .ok_or_else(|| bad("Ouster metadata without beam_altitude_angles".into()))?;
    let mode = raw
        .one("lidar_mode", &|r| r.lidar_mode.clone())
        .map_err(bad)?
        .ok_or_else(|| bad("Ouster metadata without lidar_mode".into()))?;
    if !OUSTER_MODES.contains(&mode.as_str()) {
        return Err(bad(format!(
            "lidar_mode {:?} is not an Ouster mode ({})",
            crate::input::paths::printable(&mode, false),
            OUSTER_MODES.join(", ")
        )));
    }
    let width: usize = mode
        .split('x')
        .next()
        .and_then(|w| w.parse().ok())
        .unwrap_or(0);
    let beams = elevations.len();
    let formats = raw.all(&|r| {
        r.data_format
            .clone()
            .or_else(|| r.lidar_data_format.clone())
    });
    for f in &formats {
        if let Some(p) = f.pixels_per_column.filter(|&p| p != beams) {
            return Err(bad(format!(
                "pixels_per_column {p} but beam_altitude_angles lists {beams} beams"
            )));
        }
        if let Some(c) = f.columns_per_frame.filter(|&c| c != width) {
            return Err(bad(format!(
                "columns_per_frame {c} but lidar_mode {mode} has {width} columns"
            )));
        }
    }
    if let Some(a) = raw
        .one("beam_azimuth_angles", &|r| r.beam_azimuth_angles.clone())
        .map_err(bad)?
        .filter(|a| a.len() != beams)
    {
        return Err(bad(format!(
            "beam_azimuth_angles lists {} beams but beam_altitude_angles {beams}",
            a.len()
        )));
    }
    let prod = raw
        .one("prod_line", &|r| r.prod_line.clone())
        .map_err(bad)?;
    // a product line names its beams last: OS-1-64, OS-0-128
    let named = prod
        .as_deref()
        .and_then(|p| p.rsplit('-').next())
        .and_then(|n| n.parse::<usize>().ok());
    if let Some(n) = named.filter(|&n| n != beams) {
        return Err(bad(format!(
            "prod_line {:?} has {n} beams but beam_altitude_angles lists {beams}",
            crate::input::paths::printable(prod.as_deref().unwrap_or_default(), false)
        )));
    }
    // the unit's own calibration, not a preset: named so that no one takes it for one
    let name = format!(
        "{} (metadata)",
        prod.map_or("ouster".to_string(), |p| p.to_lowercase())
    );
    check(path, name, elevations, width, RingOrder::TopFirst, true)
}

/// Reads and checks the sensor definition at `path`.
pub fn read(path: &Path) -> Result<SensorDef> {
    let bytes =
        crate::input::formats::read_regular(path, MAX_SENSOR_FILE_BYTES, "sensor definition")?;
    let text = std::str::from_utf8(&bytes)
        .map_err(|_| Error::invalid(path, "a sensor definition is UTF-8 text (YAML or JSON)"))?;
    let bad = |m: String| Error::invalid(path, m);
    // Ouster's metadata is recognised by its beam angles or its lidar mode
    if text.contains("beam_altitude_angles") || text.contains("lidar_mode") {
        return ouster(path, text);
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
        (None, Some([up, down]), _) if !(up.is_finite() && down.is_finite()) => {
            return Err(bad(format!(
                "fov_deg [{up}, {down}] is not two finite angles"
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
        || crate::input::presets::sensor_named(&name).is_some()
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
    // the range image it gives within the budget of one scan (as a --range is; a recorded
    // sensor is held to the same)
    if let Err(e) = crate::core::limits::check_range(
        elevations.len(),
        width,
        crate::core::limits::DEFAULT_SCAN_BYTES,
    ) {
        return bad(format!("{} beams x width {width}: {e}", elevations.len()));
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
            ("os-1-64 (metadata)", 1024, 64)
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
            // any spelling `--sensor` takes for a preset is a preset's name
            (
                "name: OS-1-64\nbeams: 4\nfov_deg: [1, -2]\nwidth: 8\nring: top-first\n",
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
            (
                "name: x\nbeams: 4\nfov_deg: [.inf, -2]\nwidth: 8\nring: top-first\n",
                "not two finite angles",
            ),
            (
                "name: huge\nbeams: 1024\nfov_deg: [45, -45]\nwidth: 65536\nring: top-first\n",
                "over the budget",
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

    /// Ouster metadata whose counts disagree (the trial's files) is refused, naming the field.
    #[test]
    fn ouster_metadata_whose_counts_disagree_is_refused() {
        let angles = |n: usize| -> String {
            let a: Vec<String> = (0..n)
                .map(|i| format!("{}", 16.6 - 0.5 * i as f64))
                .collect();
            format!("[{}]", a.join(","))
        };
        let a64 = angles(64);
        let ok = format!(
            r#"{{"beam_altitude_angles": {a64}, "lidar_mode": "1024x10", "prod_line": "OS-1-64", "data_format": {{"pixels_per_column": 64, "columns_per_frame": 1024}}, "beam_azimuth_angles": {a64}}}"#
        );
        let (_d, p) = write(&ok);
        assert_eq!(read(&p).unwrap().width, 1024);
        for (text, needle) in [
            (
                ok.replace("\"pixels_per_column\": 64", "\"pixels_per_column\": 128"),
                "pixels_per_column 128",
            ),
            (
                ok.replace("\"columns_per_frame\": 1024", "\"columns_per_frame\": 2048"),
                "columns_per_frame 2048",
            ),
            (ok.replace("OS-1-64", "OS-1-32"), "has 32 beams"),
            (
                ok.replace(
                    &format!("\"beam_azimuth_angles\": {a64}"),
                    &format!("\"beam_azimuth_angles\": {}", angles(10)),
                ),
                "beam_azimuth_angles lists 10",
            ),
            (ok.replace("1024x10", "1000x10"), "not an Ouster mode"),
            (ok.replace("1024x10", "1024x10x"), "not an Ouster mode"),
            (ok.replace("1024x10", "1024x7"), "not an Ouster mode"),
            (
                ok.replace("\"lidar_mode\": \"1024x10\", ", ""),
                "without lidar_mode",
            ),
            (
                r#"{"lidar_mode": "1024x10"}"#.to_string(),
                "without beam_altitude_angles",
            ),
            (
                format!(
                    r#"{{"beam_altitude_angles": {a64}, "lidar_mode": "1024x10", "beam_intrinsics": {{"beam_altitude_angles": {}}}}}"#,
                    angles(63)
                ),
                "given twice",
            ),
        ] {
            let (_d, p) = write(&text);
            let e = read(&p).unwrap_err().to_string();
            assert!(
                e.contains(needle) && e.contains("sensor.yaml"),
                "{text}: {e}"
            );
        }
    }
}
