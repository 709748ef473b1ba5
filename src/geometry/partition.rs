//! The partitions of a scan into areas that `lasermix stats` measures, each rule written once:
//! `inclination` (LaserMix's own rule, [`super::areas::areas`]), `beam` (groups of consecutive
//! range-image rows, i.e. laser beams), `azimuth` (equal sectors, [`super::areas::sector_of`]),
//! `grid` (sector × band), `radius` (rings of equal width) and `random` (the seeded control).
//! Area 0 is the top band / top beam group / the sector from −π / the innermost ring.

use super::angles::rho;
use super::fastmath::floor_nonneg_f64;
use crate::core::rng::{Rng, Stream};
use crate::core::scan::Scan;
use std::cell::{OnceCell, RefCell};
use std::collections::HashMap;
use std::rc::Rc;

/// How a scan is cut into areas.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum PartitionKind {
    /// LaserMix's inclination bands between the pitch range's bounds (0 = top)
    Inclination,
    /// groups of consecutive range-image rows, i.e. laser beams (0 = top)
    Beam,
    /// equal azimuth sectors (0 = the sector from −π)
    Azimuth,
    /// azimuth sector × inclination band: area = sector · M + band
    Grid,
    /// rings of equal width in ρ over [0, R] m (0 = innermost; beyond R, the last)
    Radius,
    /// areas drawn uniformly per point from a seeded stream (the control)
    Random,
}

impl PartitionKind {
    /// Every kind, in the order the sweep lists them.
    pub const ALL: [PartitionKind; 6] = [
        PartitionKind::Inclination,
        PartitionKind::Beam,
        PartitionKind::Azimuth,
        PartitionKind::Grid,
        PartitionKind::Radius,
        PartitionKind::Random,
    ];
    /// The kind's name, as serialised (`inclination`, `beam`, ...).
    pub fn name(self) -> &'static str {
        match self {
            PartitionKind::Inclination => "inclination",
            PartitionKind::Beam => "beam",
            PartitionKind::Azimuth => "azimuth",
            PartitionKind::Grid => "grid",
            PartitionKind::Radius => "radius",
            PartitionKind::Random => "random",
        }
    }
    /// Whether the rule needs the points' coordinates (not only their range-image pixels).
    pub fn needs_points(self) -> bool {
        !matches!(self, PartitionKind::Beam | PartitionKind::Random)
    }
}

/// One partition and every parameter it depends on.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Partition {
    /// the rule
    pub kind: PartitionKind,
    /// M: inclination bands, beam groups, sectors, rings or random areas (1 to 127)
    pub areas: usize,
    /// I: the grid's azimuth sectors (grid only)
    pub azimuth_areas: usize,
    /// LaserMix's pitch range (inclination, grid)
    pub pitch: super::areas::PitchRange,
    /// R: the outer radius of the rings in metres (radius)
    pub radius_max: f64,
    /// the seed of `random`
    pub seed: u64,
}

/// The largest M a partition takes (the inclination rule's limit).
pub const MAX_AREAS: usize = 127;

/// One scan as the partitions see it: its points where they are known, the range-image pixel
/// (row, col) of every point, the image height, and the scan's index in its dataset (the item of
/// the `random` stream, so that a scan draws the same areas whatever else is run with it).
pub struct PartitionInput<'a> {
    /// the scan's points; None where only the pixels are known (enough for `beam` and `random`)
    pub scan: Option<&'a Scan>,
    /// the range-image pixel (row, col) of every point
    pub pixels: &'a [[i32; 2]],
    /// the range image's rows
    pub height: usize,
    /// the scan's index in its dataset: its item in the `random` stream
    pub item: u64,
    rho: OnceCell<Vec<f32>>,
    /// the inclination bands and azimuth sectors already computed, by their count (the sweep's
    /// inclination, azimuth and grid partitions share them)
    bands: RefCell<HashMap<usize, Rc<Vec<u8>>>>,
    sectors: RefCell<HashMap<usize, Rc<Vec<u16>>>>,
}

impl<'a> PartitionInput<'a> {
    /// The input of one scan; ρ, the bands and the sectors are computed when first needed.
    pub fn new(scan: Option<&'a Scan>, pixels: &'a [[i32; 2]], height: usize, item: u64) -> Self {
        PartitionInput {
            scan,
            pixels,
            height,
            item,
            rho: OnceCell::new(),
            bands: RefCell::new(HashMap::new()),
            sectors: RefCell::new(HashMap::new()),
        }
    }
    /// LaserMix's `m` inclination bands of every point ([`super::areas::areas`]), once per `m`.
    fn bands(&self, m: usize, pitch: super::areas::PitchRange) -> Rc<Vec<u8>> {
        let mut cache = self.bands.borrow_mut();
        cache
            .entry(m)
            .or_insert_with(|| Rc::new(super::areas::areas(self.points(), m, pitch)))
            .clone()
    }
    /// The `m` azimuth sectors of every point ([`super::areas::sectors`]), once per `m`.
    fn sectors(&self, m: usize) -> Rc<Vec<u16>> {
        let mut cache = self.sectors.borrow_mut();
        cache
            .entry(m)
            .or_insert_with(|| Rc::new(super::areas::sectors(self.points(), m)))
            .clone()
    }
    /// The number of points (of `pixels`).
    pub fn len(&self) -> usize {
        self.pixels.len()
    }
    /// Whether the scan has no points.
    pub fn is_empty(&self) -> bool {
        self.pixels.is_empty()
    }
    fn points(&self) -> &'a Scan {
        self.scan
            .expect("a partition that needs points is only run with points (checked by the caller)")
    }
    /// ρ of every point ([`rho`], as the inclination rule computes it), once per scan.
    fn rho(&self) -> &[f32] {
        self.rho.get_or_init(|| {
            let s = self.points();
            s.x.iter().zip(&s.y).map(|(&x, &y)| rho(x, y)).collect()
        })
    }
}

/// The beam group (0 = top) of range-image row `row` of an image of `height` rows cut into `m`
/// groups of consecutive rows: ⌊row · m / height⌋ (H = 64, m = 8: eight rows a group).
#[inline]
pub fn beam_group(row: i32, height: usize, m: usize) -> u16 {
    let row = (row.max(0) as usize).min(height.saturating_sub(1));
    (row * m / height.max(1)) as u16
}

/// The ring (0 = innermost) of a point at horizontal distance `rho` among `m` rings of equal
/// width over [0, `max`] m: ⌊ρ / max · m⌋ in f64, clamped into 0…m − 1 (beyond `max`, the last
/// ring; NaN, ring 0). The floor is [`floor_nonneg_f64`], exact for these values, so that a block
/// of points vectorises.
#[inline(always)]
pub fn ring_of(rho: f32, max: f64, m: usize) -> u16 {
    (floor_nonneg_f64(rho as f64 / max * m as f64) as u32).min(m as u32 - 1) as u16
}

impl Partition {
    /// The number of areas: I·M for the grid, M otherwise.
    pub fn count(&self) -> usize {
        match self.kind {
            PartitionKind::Grid => self.azimuth_areas * self.areas,
            _ => self.areas,
        }
    }

    /// The `random` areas of the points of scan `item` (its index in its dataset), one draw per
    /// point in order: the seeded stream `Stream::StatsRandom`, uniform in 0…M − 1.
    pub fn random_draws(&self, item: u64) -> impl FnMut() -> u16 {
        let mut rng = Rng::derive(self.seed, Stream::StatsRandom, item);
        let m = self.areas as u64;
        move || rng.below(m) as u16
    }

    /// The area of every point of `input`.
    pub fn assign(&self, input: &PartitionInput) -> Vec<u16> {
        let m = self.areas;
        match self.kind {
            PartitionKind::Inclination => input
                .bands(m, self.pitch)
                .iter()
                .map(|&b| u16::from(b))
                .collect(),
            PartitionKind::Beam => {
                // the group of each row, looked up
                let groups: Vec<u16> = (0..input.height as i32)
                    .map(|r| beam_group(r, input.height, m))
                    .collect();
                let last = groups.len().saturating_sub(1);
                input
                    .pixels
                    .iter()
                    .map(|p| groups[(p[0].max(0) as usize).min(last)])
                    .collect()
            }
            PartitionKind::Azimuth => input.sectors(m).to_vec(),
            PartitionKind::Grid => {
                let bands = input.bands(m, self.pitch);
                let sectors = input.sectors(self.azimuth_areas);
                sectors
                    .iter()
                    .zip(bands.iter())
                    .map(|(&sec, &b)| sec * m as u16 + b as u16)
                    .collect()
            }
            PartitionKind::Radius => input
                .rho()
                .iter()
                .map(|&r| ring_of(r, self.radius_max, m))
                .collect(),
            PartitionKind::Random => {
                let mut draw = self.random_draws(input.item);
                (0..input.len()).map(|_| draw()).collect()
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn beam_groups_of_64_rows_are_eight_rows_each() {
        let groups: Vec<u16> = (0..64).map(|r| beam_group(r, 64, 8)).collect();
        for (r, g) in groups.iter().enumerate() {
            assert_eq!(*g as usize, r / 8);
        }
        assert_eq!(beam_group(-3, 64, 8), 0);
        assert_eq!(beam_group(99, 64, 8), 7);
        // 32 rows in 3 groups: 11, 11, 10 rows
        let g: Vec<u16> = (0..32).map(|r| beam_group(r, 32, 3)).collect();
        assert_eq!(g.iter().filter(|&&x| x == 0).count(), 11);
        assert_eq!(g.iter().filter(|&&x| x == 2).count(), 10);
    }
    #[test]
    fn rings_cover_zero_to_r_and_clamp_beyond() {
        assert_eq!(ring_of(0.0, 50.0, 5), 0);
        assert_eq!(ring_of(9.99, 50.0, 5), 0);
        assert_eq!(ring_of(10.0, 50.0, 5), 1);
        assert_eq!(ring_of(49.9, 50.0, 5), 4);
        assert_eq!(ring_of(80.0, 50.0, 5), 4);
        assert_eq!(ring_of(f32::INFINITY, 50.0, 5), 4);
        assert_eq!(ring_of(f32::NAN, 50.0, 5), 0);
        assert_eq!(ring_of(3e38, 1e-300, 127), 126);
        // the old floor in f64, on and beside every ring boundary
        for m in [1usize, 3, 5, 8, 127] {
            for k in 0..=m + 2 {
                let r = (k as f64 * 50.0 / m as f64) as f32;
                for r in [r.next_down(), r, r.next_up()] {
                    let old = ((r as f64 / 50.0 * m as f64).floor() as i64).clamp(0, m as i64 - 1);
                    assert_eq!(ring_of(r, 50.0, m) as i64, old, "m {m} rho {r}");
                }
            }
        }
    }
    #[test]
    fn grid_is_sector_times_bands_plus_band() {
        let scan = Scan {
            x: vec![10.0, -10.0, 10.0],
            y: vec![0.1, 0.1, -0.1],
            z: vec![0.0, -4.0, -4.0],
            intensity: vec![0.0; 3],
            ..Default::default()
        };
        let px = vec![[0, 0]; 3];
        let input = PartitionInput::new(Some(&scan), &px, 64, 0);
        let p = Partition {
            kind: PartitionKind::Grid,
            areas: 4,
            azimuth_areas: 2,
            pitch: crate::geometry::areas::PitchRange::SEMANTICKITTI,
            radius_max: 50.0,
            seed: 0,
        };
        let bands =
            super::super::areas::areas(&scan, 4, super::super::areas::PitchRange::SEMANTICKITTI);
        let sectors = super::super::areas::sectors(&scan, 2);
        let want: Vec<u16> = (0..3).map(|i| sectors[i] * 4 + bands[i] as u16).collect();
        assert_eq!(p.assign(&input), want);
        assert_eq!(want[0] / 4, 1, "y > 0: the second sector");
        assert_eq!(want[2] / 4, 0, "y < 0: the first sector");
    }
}
