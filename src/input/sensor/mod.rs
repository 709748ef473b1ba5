//! Which sensor scans come from: its beam count, vertical FOV and ring order measured from the
//! scans (`survey`: a [`Survey`] folded scan by scan in memory independent of their number), snapped
//! to a preset of [`crate::input::presets::SENSORS`] when one matches ([`snap`]), and the range image
//! that `convert`, `mix` and `info` use ([`decide`], [`detect`]): a preset given with `--sensor`,
//! the one `auto` finds, or the dataset's own preset.

mod file;
mod recorded;
mod survey;

pub use file::{read as read_sensor_file, SensorDef, MAX_SENSOR_FILE_BYTES};

pub use survey::{estimate_beams, Measured, Survey, BIN_DEG};

use crate::core::error::{Advice, Error, Result};
use crate::core::kind::Kind;
use crate::geometry::range_image::{RangeSpec, RingOrder, Rows};
use crate::input::dataset::{Dataset, LoadOptions};
use crate::input::presets::{beam_fov, SensorPreset, SENSORS};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// The preset a measurement matches, or None (the measured geometry is used): the same beam count,
/// the same ring order where the ring column shows one, and every measured beam within the
/// preset's FOV widened by half its beam spacing (plus 0.25° for ring medians, 1.5° for the
/// inclination percentiles of a cloud without a ring column, which the lasers' mounting offsets
/// smear: SemanticKITTI's 99.5th percentile is +2.83° for the HDL-64E's +2°), spanning at least
/// three quarters of it. Of those, the closest wins: by the mean distance of the beams to the
/// preset's elevations where every ring was measured, else by the FOV's ends.
pub fn snap(m: &Measured) -> Option<&'static SensorPreset> {
    let beams = m.beams?;
    let exact = SENSORS
        .iter()
        .filter(|s| s.beams == beams)
        .filter(|s| m.ring_order.is_none_or(|o| o == s.ring))
        .filter(|s| holds(s, m))
        .min_by(|a, b| distance(a, m).total_cmp(&distance(b, m)));
    exact.or_else(|| {
        SENSORS
            .iter()
            .filter(|s| ring_aligned(s, m))
            .min_by(|a, b| distance(a, m).total_cmp(&distance(b, m)))
    })
}

/// Whether a ring column numbered from the bottom that lacks only the top rings (up to an eighth
/// of the beams: upward beams that met nothing in the scans surveyed, as a PandarQT64's at +52°
/// do outdoors) shows `s`: every ring seen within a quarter degree and half a beam spacing of the
/// preset's beam of that ring.
fn ring_aligned(s: &SensorPreset, m: &Measured) -> bool {
    let Some(beams) = m.beams else {
        return false;
    };
    if m.ring_order != Some(RingOrder::BottomFirst)
        || s.ring != RingOrder::BottomFirst
        || beams >= s.beams
        || (s.beams - beams) * 8 > s.beams
        || m.rings.len() < 2
    {
        return false;
    }
    let e = s.beam_elevations();
    let tol = 0.25 + 0.5 * (s.up - s.down) / (s.beams - 1) as f64;
    m.rings.iter().all(|&(ring, el)| {
        (ring as usize) < s.beams && (e[s.beams - 1 - ring as usize] - el).abs() <= tol
    })
}

/// Whether every beam `m` measured lies within the FOV of `s` (see [`snap`]).
fn holds(s: &SensorPreset, m: &Measured) -> bool {
    let half = 0.5 * (s.up - s.down) / (s.beams - 1).max(1) as f64;
    let slack = half + if m.source == "ring" { 0.25 } else { 1.5 };
    let (top, bottom) = match (m.elevations.first(), m.elevations.last()) {
        (Some(&t), Some(&b)) => (t.max(b).max(m.up_deg), t.min(b).min(m.down_deg)),
        _ => (m.up_deg, m.down_deg),
    };
    top <= s.up + slack && bottom >= s.down - slack && top - bottom >= 0.75 * (s.up - s.down)
}

/// How far `m` lies from `s`: the mean distance of its beams to the preset's, in degrees, where
/// every ring was measured; else the distance of the FOV's ends.
fn distance(s: &SensorPreset, m: &Measured) -> f64 {
    if m.rings.len() >= 2 && m.ring_order == Some(s.ring) {
        let e = s.beam_elevations();
        let of = |ring: usize| match s.ring {
            RingOrder::TopFirst => e.get(ring),
            RingOrder::BottomFirst => s.beams.checked_sub(ring + 1).map(|i| &e[i]),
        };
        let d: Option<f64> = m
            .rings
            .iter()
            .map(|&(r, el)| of(r as usize).map(|x| (x - el).abs()))
            .sum();
        if let Some(d) = d {
            return d / m.rings.len() as f64;
        }
    }
    if m.elevations.len() == s.beams {
        let e = s.beam_elevations();
        return m
            .elevations
            .iter()
            .zip(&e)
            .map(|(a, b)| (a - b).abs())
            .sum::<f64>()
            / s.beams as f64;
    }
    (m.up_deg - s.up).abs() + (m.down_deg - s.down).abs()
}

/// The sensor a range image is made for, as caches and mix outputs record it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SensorRecord {
    /// the preset's name (`os1-64`, …), or `measured` for a sensor that matches none
    pub name: String,
    /// the number of beams (the range image's rows)
    pub beams: usize,
    /// the top and bottom beams' elevations, degrees (the datasheet's FOV, or the measured one)
    pub up_deg: f64,
    /// the bottom beam's elevation in degrees
    pub down_deg: f64,
    /// range image columns
    pub width: usize,
    /// how the ring column numbers the beams
    pub ring_order: RingOrder,
    /// every beam's elevation in degrees, top first, for a sensor defined by a file
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub elevations: Option<Vec<f64>>,
    /// the range image's FOV (up, down) where it is a dataset's preset image rather than the
    /// beams' FOV widened ([`dataset_record`]: nuScenes' +10° / -30°)
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fov_deg: Option<[f64; 2]>,
}

impl SensorRecord {
    /// A preset with `width` columns.
    pub fn preset(p: &SensorPreset, width: usize) -> SensorRecord {
        SensorRecord {
            name: p.name.into(),
            beams: p.beams,
            up_deg: p.up,
            down_deg: p.down,
            width,
            ring_order: p.ring,
            elevations: None,
            fov_deg: None,
        }
    }
    /// A sensor defined by a file.
    pub fn defined(d: &SensorDef) -> SensorRecord {
        SensorRecord {
            name: d.name.clone(),
            beams: d.elevations.len(),
            up_deg: d.elevations.first().copied().unwrap_or_default(),
            down_deg: d.elevations.last().copied().unwrap_or_default(),
            width: d.width,
            ring_order: d.ring_order,
            elevations: Some(d.elevations.clone()),
            fov_deg: None,
        }
    }
    /// The preset this record is, if any (a file's sensor never takes a preset's name).
    pub fn preset_of(&self) -> Option<&'static SensorPreset> {
        crate::input::presets::sensor(&self.name).filter(|p| p.beams == self.beams)
    }
    /// The range image: one row per beam by inclination; a preset's FOV as
    /// [`SensorPreset::fov`] gives it, a measured one widened by half a beam spacing.
    pub fn range(&self) -> RangeSpec {
        let fov = match (self.fov_deg, self.preset_of()) {
            (Some([up, down]), _) => (up, down),
            (None, Some(p)) => p.fov(),
            (None, None) => beam_fov(self.beams, self.up_deg, self.down_deg),
        };
        crate::input::presets::beam_image(self.beams, self.width, fov, self.ring_order)
    }
    /// `os1-64: 64 beams, +22.5°/-22.5°, 2048 columns, ring 0 at the top`
    pub fn describe(&self) -> String {
        format!(
            "{}: {} beams, {:+}°/{:+}°, {} columns, ring 0 at the {}",
            self.name,
            self.beams,
            self.up_deg,
            self.down_deg,
            self.width,
            match self.ring_order {
                RingOrder::TopFirst => "top",
                RingOrder::BottomFirst => "bottom",
            }
        )
    }
}

/// The sensor a mix output of a `kind` dataset records where no sensor decided its image (None:
/// the KITTI layout it is written in reads back with SemanticKITTI's preset, the right one): for
/// nuScenes, its HDL-32E with nuScenes' preset image (32×1920, +10° / -30°).
pub fn dataset_record(kind: Kind) -> Option<SensorRecord> {
    if kind != Kind::NuScenes {
        return None;
    }
    let (r, p) = (
        crate::input::presets::range(kind),
        crate::input::presets::sensor("hdl32")?,
    );
    Some(SensorRecord {
        width: r.width,
        ring_order: r.ring_order,
        fov_deg: Some([r.fov_up, r.fov_down]),
        ..SensorRecord::preset(p, r.width)
    })
}

/// The record a measurement gives: its preset ([`snap`], with the smallest of the preset's widths
/// that holds the measured points per beam), or else the measured sensor itself (its width the
/// points per beam rounded up to a multiple of 64, or 2048 when unknown); None without a beam count.
pub fn record_of(m: &Measured) -> Option<SensorRecord> {
    let beams = m.beams?;
    let fits = |w: usize| {
        m.points_per_beam
            .is_none_or(|p| p as f64 <= 1.02 * w as f64)
    };
    if let Some(p) = snap(m) {
        let width = match m.points_per_beam {
            Some(_) => p
                .column_modes()
                .iter()
                .copied()
                .find(|&w| fits(w))
                .unwrap_or(p.width),
            None => p.width,
        };
        return Some(SensorRecord::preset(p, width));
    }
    if !(2..=1024).contains(&beams) || m.up_deg <= m.down_deg {
        return None;
    }
    let width = m
        .points_per_beam
        .map_or(2048, |p| p.div_ceil(64).clamp(1, 64) * 64);
    Some(SensorRecord {
        name: "measured".into(),
        beams,
        up_deg: m.up_deg,
        down_deg: m.down_deg,
        width,
        ring_order: m.ring_order.unwrap_or(RingOrder::BottomFirst),
        elevations: None,
        fov_deg: None,
    })
}

/// What `--sensor` asks for.
#[derive(Clone, Debug, PartialEq)]
pub enum Choice {
    /// `auto`: the sensor measured from the scans, snapped to a preset where one matches
    Auto,
    /// a preset named by `--sensor NAME`
    Preset(&'static SensorPreset),
    /// a sensor defined by a file (`--sensor FILE`, [`read_sensor_file`])
    Defined(std::sync::Arc<SensorDef>),
}

/// A sensor by what names it: `auto`, a preset's name ([`crate::input::presets::SENSORS`]), or
/// the path of a sensor file ([`read_sensor_file`]); an error says which names exist.
pub fn choice(s: &str) -> std::result::Result<Choice, String> {
    if s == "auto" {
        return Ok(Choice::Auto);
    }
    if let Some(p) = crate::input::presets::sensor_named(s) {
        return Ok(Choice::Preset(p));
    }
    let path = std::path::Path::new(s);
    if path.exists() {
        return read_sensor_file(path)
            .map(|d| Choice::Defined(std::sync::Arc::new(d)))
            .map_err(|e| e.to_string());
    }
    // a file's name that is not there: said so, rather than "neither a preset nor a file"
    let ext = path.extension().and_then(|e| e.to_str()).unwrap_or("");
    if ["yaml", "yml", "json"].contains(&ext.to_ascii_lowercase().as_str()) {
        return Err(format!("{s}: no such sensor file"));
    }
    let names: Vec<&str> = crate::input::presets::SENSORS
        .iter()
        .map(|p| p.name)
        .collect();
    Err(format!(
        "{s:?} is neither a sensor preset ({}; or its model, as VLP-32C), auto, nor a sensor \
         file (YAML or JSON, or \
         Ouster's metadata JSON; docs/formats.md \"Sensors\")",
        names.join(", ")
    ))
}

/// The range image a command uses, and where it came from.
#[derive(Clone, Debug)]
pub struct Decided {
    /// the range image (before `--range`, `--fov` and `--rows` apply)
    pub range: RangeSpec,
    /// the sensor, when a sensor preset or a measured sensor decided the image (None: the
    /// dataset's own preset)
    pub sensor: Option<SensorRecord>,
    /// how it was chosen, for the command's output
    pub how: How,
    /// what `auto` measured, per group (recording topic), when it measured
    pub measured: Vec<(String, Measured)>,
}

impl Decided {
    /// LaserMix's pitch range (down, up) in degrees for scans recorded as `scans`: the sensor's
    /// FOV where a sensor decided the image, else the dataset's preset
    /// ([`crate::input::presets::pitch`]: SemanticKITTI's −25…3°, nuScenes' −30…10°), as mmdet3d's
    /// configs set it per dataset. One rule for `mix`, `stats` and Python's `Dataset.pitch`.
    pub fn pitch(&self, scans: crate::core::kind::Kind) -> (f64, f64) {
        match self.sensor {
            Some(_) => (self.range.fov_down, self.range.fov_up),
            None => crate::input::presets::pitch(scans),
        }
    }
    /// Where a sensor given (`--sensor PRESET` or a sensor file) contradicts what the scans'
    /// ring column shows, one sentence each: another ring order (the image comes out upside
    /// down), more beams or under 7/8 of them (rings past the image, or rows left empty), or beams measured
    /// outside the sensor's FOV by more than a beam (clamped onto the edge rows). Empty when the
    /// sensor was not given, or nothing was measured by ring.
    pub fn disagreements(&self) -> Vec<String> {
        let (How::Given(_), Some(s)) = (&self.how, &self.sensor) else {
            return Vec::new();
        };
        let spacing = (s.up_deg - s.down_deg) / (s.beams.max(2) - 1) as f64;
        let mut out = Vec::new();
        for (group, m) in self.measured.iter().filter(|(_, m)| m.source == "ring") {
            let at = if group.is_empty() {
                String::new()
            } else {
                format!(" in {}", crate::input::paths::printable(group, false))
            };
            if let Some(o) = m.ring_order.filter(|&o| o != s.ring_order) {
                out.push(format!(
                    "the scans{at} number their rings {}, {} {}: its range image comes out upside down",
                    o.name(),
                    s.name,
                    s.ring_order.name()
                ));
            }
            // (a few rings fewer is a sensor whose top beams met nothing: the sky)
            if let Some(b) = m.beams.filter(|&b| b > s.beams || b * 8 < s.beams * 7) {
                out.push(format!(
                    "the scans{at} show {b} beams, {} has {}",
                    s.name, s.beams
                ));
            }
            if m.up_deg > s.up_deg + spacing || m.down_deg < s.down_deg - spacing {
                out.push(format!(
                    "the scans{at} have beams from {:+.2}° to {:+.2}°, outside {}'s {:+.2}° / {:+.2}°",
                    m.up_deg, m.down_deg, s.name, s.up_deg, s.down_deg
                ));
            }
        }
        out
    }
}

/// How the range image of a command was chosen.
#[derive(Clone, Debug, PartialEq)]
#[non_exhaustive]
pub enum How {
    /// the dataset's own preset: no sensor was asked for
    DatasetPreset(Kind),
    /// the sensor a mix output records (`mix.jsonl`)
    Recorded(String),
    /// the sensor given (a preset or a sensor definition), described
    Given(String),
    /// the sensor `auto` surveyed, described
    Surveyed(String),
    /// `auto` found no beam count, and the named preset was used
    NoBeamCount(&'static str),
}

impl std::fmt::Display for How {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            How::DatasetPreset(k) => write!(f, "the {} preset", k.name()),
            How::Recorded(d) => write!(f, "the sensor mix.jsonl records: {d}"),
            How::Given(d) => write!(f, "the sensor given: {d}"),
            How::Surveyed(d) => write!(f, "the sensor surveyed: {d}"),
            How::NoBeamCount(p) => write!(f, "the {p} preset (the survey found no beam count)"),
        }
    }
}

impl serde::Serialize for How {
    fn serialize<S: serde::Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        s.collect_str(self)
    }
}

/// Whether `auto` is the default for `ds`: MCAP recordings and single files. KITTI and nuScenes
/// datasets keep their presets unless `--sensor` is given.
pub fn auto_by_default(ds: &Dataset) -> bool {
    ds.kind == Kind::Mcap || ds.root.is_file()
}

/// The range image for `ds` under `choice` (None: the default, [`auto_by_default`]), from the
/// surveys of its groups (a recording's topic for MCAP; the whole dataset otherwise). `auto`
/// refuses groups that show different sensors, and falls back to the dataset's preset when no
/// group shows a beam count.
pub fn decide(
    ds: &Dataset,
    choice: Option<Choice>,
    groups: &[(String, Survey)],
) -> Result<Decided> {
    // a mix output keeps the sensor it was made for, and its rows by ring where `mix` wrote
    // its scans' rings beside them (`ring/*.ring`, for inputs with a ring column)
    if choice.is_none() {
        if let Some(rec) = recorded::read(&ds.root)? {
            let mut range = rec.range();
            if ds.scans.iter().all(|s| s.ring.is_some()) {
                range.rows = Rows::Ring;
            }
            return Ok(Decided {
                range,
                how: How::Recorded(rec.describe()),
                sensor: Some(rec),
                measured: Vec::new(),
            });
        }
    }
    let preset = crate::input::presets::range(ds.source.scans);
    let choice = match choice {
        Some(c) => c,
        None if auto_by_default(ds) => Choice::Auto,
        None => {
            return Ok(Decided {
                range: preset,
                sensor: None,
                how: How::DatasetPreset(ds.source.scans),
                measured: Vec::new(),
            })
        }
    };
    let measured: Vec<(String, Measured)> = groups
        .iter()
        .filter_map(|(g, s)| s.measure().map(|m| (g.clone(), m)))
        .collect();
    // a ring column in every group surveyed: each beam its own row, by its ring
    let by_ring = |mut range: RangeSpec| {
        if !measured.is_empty() && measured.iter().all(|(_, m)| m.source == "ring") {
            range.rows = Rows::Ring;
        }
        range
    };
    let given = match &choice {
        Choice::Preset(p) => Some(SensorRecord::preset(p, p.width)),
        Choice::Defined(d) => Some(SensorRecord::defined(d)),
        Choice::Auto => None,
    };
    if let Some(rec) = given {
        return Ok(Decided {
            range: by_ring(rec.range()),
            how: How::Given(rec.describe()),
            sensor: Some(rec),
            measured,
        });
    }
    let records: Vec<(&String, SensorRecord)> = measured
        .iter()
        .filter_map(|(g, m)| record_of(m).map(|r| (g, r)))
        .collect();
    let Some((_, first)) = records.first() else {
        return Ok(Decided {
            range: preset,
            sensor: None,
            how: How::NoBeamCount(if ds.source.scans == Kind::Mcap {
                "semantickitti"
            } else {
                ds.source.scans.name()
            }),
            measured,
        });
    };
    if let Some((g, other)) = records.iter().find(|(_, r)| r != first) {
        return Err(Error::advised(
            &ds.root,
            format!(
                "the survey finds different sensors in the recordings ({} in {}, {} in {})",
                first.describe(),
                crate::input::paths::printable(records[0].0, false),
                other.describe(),
                crate::input::paths::printable(g, false)
            ),
            Advice::SeparateOrGiveSensor,
        ));
    }
    let first = first.clone();
    let range = by_ring(first.range());
    Ok(Decided {
        range,
        how: How::Surveyed(first.describe()),
        sensor: Some(first),
        measured,
    })
}

/// The group a scan's sensor is surveyed in: its recording's topic for MCAP, one group otherwise.
pub fn group_of(ds: &Dataset, i: usize) -> &str {
    if ds.kind == Kind::Mcap {
        &ds.scans[i].sequence
    } else {
        ""
    }
}

/// [`decide`] for a command that has not read the scans: `auto` surveys up to `per_group` scans
/// of each group, evenly spread (scans that fail to load are left to the command to report).
pub fn detect(
    ds: &Dataset,
    choice: Option<Choice>,
    load: LoadOptions,
    per_group: usize,
) -> Result<Decided> {
    // a preset given: one scan per group tells whether the scans have a ring column
    let per_group = match choice {
        Some(Choice::Auto) => per_group,
        Some(Choice::Preset(_) | Choice::Defined(_)) => 1,
        None if auto_by_default(ds) => per_group,
        None => return decide(ds, choice, &[]),
    };
    let mut members: BTreeMap<&str, Vec<usize>> = BTreeMap::new();
    for i in 0..ds.scans.len() {
        members.entry(group_of(ds, i)).or_default().push(i);
    }
    use rayon::prelude::*;
    let groups: Vec<(String, Survey)> = members
        .into_iter()
        .map(|(g, idx)| {
            let k = per_group.clamp(1, idx.len());
            let picks: Vec<usize> = (0..k).map(|j| idx[j * idx.len() / k]).collect();
            let survey = picks
                .par_iter()
                .filter_map(|&i| ds.load(&ds.scans[i], load).ok())
                .map(|l| Survey::of_loaded(&l.scan, l.origin))
                .reduce(Survey::default, |mut a, b| {
                    a.merge(b);
                    a
                });
            (g.to_string(), survey)
        })
        .collect();
    decide(ds, choice, &groups)
}

#[cfg(test)]
mod tests {
    use super::*;
    fn measured(beams: usize, up: f64, down: f64, order: Option<RingOrder>) -> Measured {
        Measured {
            beams: Some(beams),
            up_deg: up,
            down_deg: down,
            source: if order.is_some() {
                "ring"
            } else {
                "scan-order"
            }
            .into(),
            ring_order: order,
            points_per_beam: None,
            elevations: Vec::new(),
            rings: Vec::new(),
        }
    }
    #[test]
    fn measurements_snap_to_the_closest_preset() {
        let name = |m: &Measured| snap(m).map(|p| p.name);
        // the real SemanticKITTI scan's percentiles (../shared/data README)
        assert_eq!(name(&measured(64, 2.83, -23.89, None)), Some("hdl64"));
        assert_eq!(
            name(&measured(64, 22.3, -22.4, Some(RingOrder::TopFirst))),
            Some("os1-64")
        );
        // an Ouster-like FOV numbered from the bottom is no Ouster
        assert_eq!(
            name(&measured(64, 22.3, -22.4, Some(RingOrder::BottomFirst))),
            None
        );
        // the nuScenes keyframe's ring medians: ring 0 at -30.6°, ring 31 near +10.6°
        assert_eq!(
            name(&measured(32, 10.6, -30.6, Some(RingOrder::BottomFirst))),
            Some("hdl32")
        );
        assert_eq!(name(&measured(32, 14.8, -24.9, None)), Some("vlp32"));
        assert_eq!(name(&measured(16, 15.0, -15.0, None)), Some("vlp16"));
        assert_eq!(name(&measured(128, 44.0, -44.5, None)), Some("os0-128"));
        assert_eq!(name(&measured(40, 15.0, -25.0, None)), None);
        // a sensor that matches nothing keeps what was measured
        let r = record_of(&measured(40, 15.0, -25.0, None)).unwrap();
        assert_eq!((r.name.as_str(), r.beams, r.width), ("measured", 40, 2048));
        assert_eq!(r.range().height, 40);
    }
}
