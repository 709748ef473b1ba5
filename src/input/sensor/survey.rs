//! The measurement of a sensor from its scans: the beam count (ring column or azimuth
//! wrap-arounds), the beams' vertical FOV (per-ring median inclinations or inclination
//! percentiles) and the ring order, folded scan by scan into a [`Survey`] whose size does not grow
//! with the number of scans.

use crate::core::scan::Scan;
use crate::geometry::angles::inclination;
use crate::geometry::range_image::RingOrder;
use serde::Serialize;
use std::collections::BTreeMap;

/// The inclination histogram's bin, in degrees: percentiles are bin centres, within ±0.005°.
pub const BIN_DEG: f64 = 0.01;
const BINS: usize = (180.0 / BIN_DEG) as usize;

/// Beam count from the ring column, or from the number of azimuth wrap-arounds in point order
/// (sensor-ordered scans such as KITTI's unroll beam after beam); None when neither is plausible.
pub fn estimate_beams(scan: &Scan) -> Option<(usize, &'static str)> {
    if let Some(r) = &scan.ring {
        let mut seen = vec![false; 65536];
        r.iter().for_each(|&v| seen[v as usize] = true);
        return Some((seen.iter().filter(|s| **s).count(), "ring"));
    }
    if scan.len() < 1000 {
        return None;
    }
    // A beam sweeps one revolution, so each beam holds one ±180° wrap. A scan that starts at ±180°
    // has wraps + 1 segments, one per beam; a scan that starts mid-revolution (as KITTI's do) splits
    // one beam between its first and last segment. Wraps closer than `min_gap` points are noise.
    let min_gap = scan.len() / 512;
    let mut cuts = vec![0usize];
    let mut prev = scan.y[0].atan2(scan.x[0]);
    for i in 1..scan.len() {
        let yaw = scan.y[i].atan2(scan.x[i]);
        if (yaw - prev).abs() > std::f32::consts::PI && i - cuts[cuts.len() - 1] >= min_gap {
            cuts.push(i);
        }
        prev = yaw;
    }
    cuts.push(scan.len());
    let mut segments: Vec<usize> = cuts.windows(2).map(|w| w[1] - w[0]).collect();
    let wraps = segments.len() - 1;
    let (first, last) = (segments[0], segments[segments.len() - 1]);
    segments.sort_unstable();
    let median = segments[segments.len() / 2];
    let beams = if wraps >= 2 && (first + last) * 2 < median * 3 {
        wraps
    } else {
        wraps + 1
    };
    (8..=256).contains(&beams).then_some((beams, "scan-order"))
}

/// What a group of scans shows of its sensor. Its size depends on the inclinations and rings
/// seen, never on the number of scans: scans are added one at a time and surveys merge.
#[derive(Clone, Debug, Default)]
pub struct Survey {
    /// the number of scans surveyed
    pub scans: usize,
    /// the points of those scans (returns at the origin, dropped when loading, not counted)
    pub points: u64,
    /// inclination histogram: bin (0.01° from −90°) → points
    hist: BTreeMap<u16, u64>,
    min: Option<f32>,
    max: Option<f32>,
    /// scans per beam estimate (count, source)
    votes: BTreeMap<(usize, &'static str), usize>,
    /// per ring: sum of the scans' median inclinations (degrees) and the number of scans
    rings: BTreeMap<u16, (f64, u64)>,
    /// the most points one ring held in one scan
    max_per_ring: usize,
    /// the most points one scan held with its dropped origin points (an organised cloud's
    /// beams × columns)
    max_raw: usize,
}

/// A survey's measurement of its sensor.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Measured {
    /// the beam count, when one could be estimated
    pub beams: Option<usize>,
    /// "ring" (the ring column), "scan-order" (azimuth wrap-arounds in point order) or "none"
    pub source: String,
    /// the top and bottom beams' elevations in degrees: the ring column's highest and lowest
    /// median inclination, or else the 99.5th and 0.5th inclination percentiles
    pub up_deg: f64,
    /// the bottom beam's elevation in degrees (see `up_deg`)
    pub down_deg: f64,
    /// the ring order, when the ring column shows it
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ring_order: Option<RingOrder>,
    /// the most points one ring held in one scan, or one scan with its origin points over the beams
    /// (an organised cloud's columns)
    #[serde(skip_serializing_if = "Option::is_none")]
    pub points_per_beam: Option<usize>,
    /// every beam's elevation (its ring's median inclination) in degrees, top beam first, when the
    /// ring column showed every ring from 0 to the last; empty otherwise
    #[serde(skip)]
    pub elevations: Vec<f64>,
    /// each ring seen and its median inclination in degrees, by ring
    #[serde(skip)]
    pub rings: Vec<(u16, f64)>,
}

impl Survey {
    /// The survey of one scan.
    pub fn of_scan(scan: &Scan) -> Survey {
        Survey::of_loaded(scan, 0)
    }

    /// The survey of a loaded scan whose `origin` returns at the origin were dropped.
    pub fn of_loaded(scan: &Scan, origin: usize) -> Survey {
        let mut dense = vec![0u32; BINS];
        let mut s = Survey {
            scans: 1,
            points: scan.len() as u64,
            max_raw: scan.len() + origin,
            ..Default::default()
        };
        let mut per_ring: BTreeMap<u16, Vec<f32>> = BTreeMap::new();
        for i in 0..scan.len() {
            let deg = inclination(scan.x[i], scan.y[i], scan.z[i]).to_degrees();
            s.min = Some(s.min.map_or(deg, |m| m.min(deg)));
            s.max = Some(s.max.map_or(deg, |m| m.max(deg)));
            let b = (((deg as f64) + 90.0) / BIN_DEG)
                .floor()
                .clamp(0.0, (BINS - 1) as f64) as usize;
            dense[b] += 1;
            if let Some(r) = &scan.ring {
                per_ring.entry(r[i]).or_default().push(deg);
            }
        }
        for (b, &n) in dense.iter().enumerate() {
            if n > 0 {
                s.hist.insert(b as u16, n as u64);
            }
        }
        for (ring, mut v) in per_ring {
            s.max_per_ring = s.max_per_ring.max(v.len());
            let mid = v.len() / 2;
            let (_, m, _) = v.select_nth_unstable_by(mid, f32::total_cmp);
            s.rings.insert(ring, (*m as f64, 1));
        }
        if let Some(b) = estimate_beams(scan) {
            s.votes.insert(b, 1);
        }
        s
    }

    /// Adds `other` into this survey.
    pub fn merge(&mut self, other: Survey) {
        self.scans += other.scans;
        self.points += other.points;
        for (b, n) in other.hist {
            *self.hist.entry(b).or_insert(0) += n;
        }
        self.min = match (self.min, other.min) {
            (Some(a), Some(b)) => Some(a.min(b)),
            (a, b) => a.or(b),
        };
        self.max = match (self.max, other.max) {
            (Some(a), Some(b)) => Some(a.max(b)),
            (a, b) => a.or(b),
        };
        for (k, n) in other.votes {
            *self.votes.entry(k).or_insert(0) += n;
        }
        for (r, (sum, n)) in other.rings {
            let e = self.rings.entry(r).or_insert((0.0, 0));
            e.0 += sum;
            e.1 += n;
        }
        self.max_per_ring = self.max_per_ring.max(other.max_per_ring);
        self.max_raw = self.max_raw.max(other.max_raw);
    }

    /// The smallest and largest inclination seen, in degrees.
    pub fn range_deg(&self) -> Option<(f32, f32)> {
        Some((self.min?, self.max?))
    }

    /// The `q`-th inclination quantile (0…1) in degrees, the centre of its 0.01° bin.
    pub fn percentile(&self, q: f64) -> Option<f64> {
        let total: u64 = self.hist.values().sum();
        if total == 0 {
            return None;
        }
        let target = (q * total as f64).ceil().max(1.0) as u64;
        let mut acc = 0;
        for (&b, &n) in &self.hist {
            acc += n;
            if acc >= target {
                return Some((b as f64 + 0.5) * BIN_DEG - 90.0);
            }
        }
        Some(90.0)
    }

    /// The beam estimate (count, source) most scans gave.
    pub fn beam_estimate(&self) -> Option<(usize, &'static str)> {
        self.votes.iter().max_by_key(|(_, n)| **n).map(|(b, _)| *b)
    }

    /// What the scans show of their sensor; None without points.
    pub fn measure(&self) -> Option<Measured> {
        let (p_lo, p_hi) = (self.percentile(0.005)?, self.percentile(0.995)?);
        let medians: Vec<(u16, f64)> = self
            .rings
            .iter()
            .map(|(&r, &(sum, n))| (r, sum / n as f64))
            .collect();
        if let (Some(first), Some(last)) = (medians.first(), medians.last()) {
            let up = medians
                .iter()
                .map(|m| m.1)
                .fold(f64::NEG_INFINITY, f64::max);
            let down = medians.iter().map(|m| m.1).fold(f64::INFINITY, f64::min);
            let order = (medians.len() >= 2).then_some(if first.1 > last.1 {
                RingOrder::TopFirst
            } else {
                RingOrder::BottomFirst
            });
            let beams = last.0 as usize + 1;
            let mut elevations: Vec<f64> = if medians.len() == beams {
                medians.iter().map(|m| m.1).collect()
            } else {
                Vec::new()
            };
            if order == Some(RingOrder::BottomFirst) {
                elevations.reverse();
            }
            return Some(Measured {
                // rings count from 0: the highest ring seen is the last beam, even if a beam
                // between had no return
                beams: Some(beams),
                source: "ring".into(),
                up_deg: round2(up),
                down_deg: round2(down),
                ring_order: order,
                points_per_beam: Some(self.max_per_ring.max(self.max_raw.div_ceil(beams))),
                elevations,
                rings: medians,
            });
        }
        let beams = self.beam_estimate();
        Some(Measured {
            beams: beams.map(|b| b.0),
            source: beams.map_or("none", |b| b.1).into(),
            up_deg: round2(p_hi),
            down_deg: round2(p_lo),
            ring_order: None,
            points_per_beam: None,
            elevations: Vec::new(),
            rings: Vec::new(),
        })
    }
}

fn round2(v: f64) -> f64 {
    (v * 100.0).round() / 100.0
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn ring_medians_give_the_fov_and_the_order() {
        // four beams at +3, +1, -1, -3 degrees numbered from the top
        let mut scan = Scan::default();
        for (ring, el) in [3.0f32, 1.0, -1.0, -3.0].iter().enumerate() {
            for k in 0..100 {
                let yaw = k as f32 * 0.06;
                scan.x.push(10.0 * yaw.cos());
                scan.y.push(10.0 * yaw.sin());
                scan.z.push(10.0 * el.to_radians().tan());
                scan.intensity.push(0.0);
                scan.ring.get_or_insert_with(Vec::new).push(ring as u16);
            }
        }
        let mut s = Survey::of_scan(&scan);
        s.merge(Survey::of_scan(&scan));
        let m = s.measure().unwrap();
        assert_eq!(m.beams, Some(4));
        assert_eq!(m.ring_order, Some(RingOrder::TopFirst));
        assert_eq!((m.up_deg, m.down_deg), (3.0, -3.0));
        assert_eq!(m.points_per_beam, Some(100));
        assert_eq!(m.elevations.len(), 4);
        assert!((m.elevations[0] - 3.0).abs() < 1e-4 && (m.elevations[3] + 3.0).abs() < 1e-4);
        assert_eq!(s.scans, 2);
    }
}
