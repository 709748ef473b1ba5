//! Range projection, exactly as semantic-kitti-api's `LaserScan.do_range_projection` computes it:
//! in f32, in the same order of operations, so that every point lands in the same pixel.
//!
//! depth = ‖(x, y, z)‖; yaw = −atan2(y, x); pitch = asin(z / depth);
//! col = floor(0.5·(yaw/π + 1)·W), row = floor((1 − (pitch + |fov_down|)/fov)·H), both clamped.
//! The closest point owns its pixel; at equal depth the lowest point index wins. Unlike the
//! reference, the pixel owned by point 0 is not marked empty (its `proj_mask = proj_idx > 0`).
//!
//! atan2 and asin are evaluated correctly rounded to f32 ([`super::angles`]), as numpy's own
//! float32 loops give them at pixel level. Only points near a pixel boundary need that exact
//! evaluation; the others are placed by a bounded estimate ([`super::fastmath`]).

use super::angles::{asin_f32, atan2_f32};
use super::fastmath::{any_flagged, fast_atan2, floor_f32, floor_near, ATAN2_MAX_ERR};
use crate::core::error::{Advice, Error, Result};
use crate::core::scan::Scan;

/// How rows are chosen.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Rows {
    /// from the inclination and the vertical FOV (semantic-kitti-api)
    Inclination,
    /// from the ring column: row = H − 1 − ring where ring 0 is the bottom beam (Velodyne,
    /// nuScenes: 31 − ring), row = ring where ring 0 is the top beam (Ouster, Hesai)
    Ring,
}

impl Rows {
    /// `inclination` or `ring`, as outputs and `--rows` write it.
    pub fn name(self) -> &'static str {
        match self {
            Rows::Inclination => "inclination",
            Rows::Ring => "ring",
        }
    }
}

/// How a sensor numbers its beams in the ring column.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RingOrder {
    /// ring 0 is the lowest beam (Velodyne, nuScenes)
    BottomFirst,
    /// ring 0 is the highest beam (Ouster, Hesai)
    TopFirst,
}

impl RingOrder {
    /// The order's name, as serialised (`bottom-first`, `top-first`).
    pub fn name(self) -> &'static str {
        match self {
            RingOrder::BottomFirst => "bottom-first",
            RingOrder::TopFirst => "top-first",
        }
    }
    /// The row of ring `ring` in an image of `height` rows, clamped into it.
    #[inline]
    pub fn row(self, ring: i64, height: usize) -> i32 {
        let h = height as i64;
        let row = match self {
            RingOrder::BottomFirst => h - 1 - ring,
            RingOrder::TopFirst => ring,
        };
        row.clamp(0, h - 1) as i32
    }
}

/// Whether (`up`, `down`) in degrees is a vertical field of view: −90 ≤ down < up ≤ 90.
pub fn valid_fov(up: f64, down: f64) -> bool {
    -90.0 <= down && down < up && up <= 90.0
}

/// Range image geometry.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct RangeSpec {
    /// rows of the image (H)
    pub height: usize,
    /// columns of the image (W), covering the full 360° of azimuth
    pub width: usize,
    /// degrees, e.g. 3.0
    pub fov_up: f64,
    /// degrees, e.g. -25.0
    pub fov_down: f64,
    /// how each point's row is chosen
    pub rows: Rows,
    /// the ring column's order, for [`Rows::Ring`]
    pub ring_order: RingOrder,
}

/// The projection of one scan.
#[derive(Clone, Debug, PartialEq)]
pub struct RangeImage {
    /// rows (H)
    pub height: usize,
    /// columns (W)
    pub width: usize,
    /// (row, col) of every point, out-of-FOV points clamped into the image
    pub point_pixel: Vec<[i32; 2]>,
    /// depth of every point (f32, as the reference computes it)
    pub depth: Vec<f32>,
    /// H×W: index of the point owning each pixel, −1 where empty
    pub index: Vec<i32>,
}

#[inline]
fn clamp_index(f: f32, n: usize) -> i32 {
    // numpy: minimum(n - 1), maximum(0) after the floor
    f.clamp(0.0, (n - 1) as f32) as i32
}

/// Constants of the formulas, rounded to f32 where numpy rounds them.
#[derive(Clone, Copy, Debug)]
pub struct Consts {
    /// the image's width and height, as the f32 factors of the formulas and as sizes
    pub w: f32,
    /// the image's height as an f32 factor
    pub h: f32,
    /// the image's width, in columns
    pub width: usize,
    /// the image's height, in rows
    pub height: usize,
    /// |fov_down|, in radians
    pub fov_down_abs: f32,
    /// the vertical FOV |fov_down| + |fov_up|, in radians
    pub fov: f32,
    /// how close to a column/row boundary the fast estimate must not come
    pub col_margin: f32,
    /// the same margin for a row boundary, in rows (`col_margin` is in columns)
    pub row_margin: f32,
}

impl Consts {
    /// The constants of `spec`'s image: its FOV from degrees to radians in f64, then to f32.
    pub fn new(spec: &RangeSpec) -> Self {
        // the reference computes these as Python floats (f64); numpy casts them to f32 when
        // they meet the f32 arrays
        let up = spec.fov_up / 180.0 * std::f64::consts::PI;
        let down = spec.fov_down / 180.0 * std::f64::consts::PI;
        let fov = down.abs() + up.abs();
        let (w, h) = (spec.width as f32, spec.height as f32);
        // estimate error (ATAN2_MAX_ERR, scaled to pixels) plus f32 rounding of either evaluation
        let slack = 8.0 * f32::EPSILON;
        Consts {
            w,
            h,
            width: spec.width,
            height: spec.height,
            fov_down_abs: down.abs() as f32,
            fov: fov as f32,
            col_margin: w * (ATAN2_MAX_ERR / std::f32::consts::TAU + slack),
            row_margin: h * (ATAN2_MAX_ERR / fov as f32 + slack),
        }
    }
    /// The column before the floor, estimated: within `col_margin` of the exact value (products
    /// with reciprocals, ≤ 1 ulp more than the divisions, are covered by the margin).
    #[inline(always)]
    pub fn col_estimate(&self, x: f32, y: f32) -> f32 {
        0.5f32 * (-fast_atan2(y, x) * (1.0 / std::f32::consts::PI) + 1.0f32) * self.w
    }
    /// The row before the floor, estimated from the inclination atan2(z, ρ).
    #[inline(always)]
    pub fn row_estimate(&self, z: f32, rho: f32) -> f32 {
        (1.0f32 - (fast_atan2(z, rho) + self.fov_down_abs) * (1.0 / self.fov)) * self.h
    }
    /// The column before the floor, as the reference computes it.
    #[inline(always)]
    pub fn col_exact(&self, x: f32, y: f32) -> f32 {
        0.5f32 * (-atan2_f32(y, x) / std::f32::consts::PI + 1.0f32) * self.w
    }
    /// The row before the floor, as the reference computes it (its `+ 1e-8` kept, lost in f32).
    #[inline(always)]
    pub fn row_exact(&self, z: f32, depth: f32) -> f32 {
        let pitch = asin_f32(z / (depth + 1e-8f32));
        (1.0f32 - (pitch + self.fov_down_abs) / self.fov) * self.h
    }
    /// The column of the reference: [`Consts::col_exact`] floored and clamped into the image.
    #[inline]
    pub fn col_exact_index(&self, x: f32, y: f32) -> i32 {
        clamp_index(floor_f32(self.col_exact(x, y)), self.width)
    }
    /// The row of the reference: [`Consts::row_exact`] floored and clamped into the image.
    #[inline]
    pub fn row_exact_index(&self, z: f32, depth: f32) -> i32 {
        clamp_index(floor_f32(self.row_exact(z, depth)), self.height)
    }
}

/// The half-width (m) of the square about the sensor, in x and y, whose points are taken for
/// firings without a return rather than for surfaces: nuScenes keeps every firing, those with no
/// return about 0.45 m from the sensor (the real keyframe in ../shared/data holds 8,274 of its
/// 34,688 points there), and they share range-image pixels. The devkit drops the same points
/// (`LidarPointCloud.remove_close`, |x| < r and |y| < r, with `from_file_multisweep`'s
/// `min_distance = 1.0`).
pub const NEAR_SENSOR_M: f32 = 1.0;

/// The points of `scan` within [`NEAR_SENSOR_M`] of the sensor in both x and y.
pub fn near_sensor(scan: &Scan) -> usize {
    scan.x
        .iter()
        .zip(&scan.y)
        .filter(|(x, y)| x.abs() < NEAR_SENSOR_M && y.abs() < NEAR_SENSOR_M)
        .count()
}

/// Whether `scan` can be projected under `spec`'s rows: rows by ring need a ring column, and
/// every ring a row of its own (a ring beyond the image's rows would be clamped onto its edge
/// row, silently stacking beams there). The error names `path`, the scan's points file.
pub fn check_rings(scan: &Scan, spec: &RangeSpec, path: &std::path::Path) -> Result<()> {
    if spec.rows != Rows::Ring {
        return Ok(());
    }
    let Some(ring) = scan.ring.as_deref() else {
        return Err(Error::invalid(
            path,
            "rows by ring need a ring column, and this scan has none",
        ));
    };
    match ring.iter().max() {
        Some(&top) if usize::from(top) >= spec.height => Err(Error::advised(
            path,
            format!(
                "ring {top} does not fit a range image of {} rows (rows by ring take one row \
                 per beam)",
                spec.height
            ),
            Advice::RingRows {
                rows: u32::from(top) + 1,
            },
        )),
        _ => Ok(()),
    }
}

/// Projects a scan into a range image. Block by block, one loop estimates every point's depth,
/// column and row with branch-free arithmetic and the next floors them and flags estimates near a
/// pixel boundary (both vectorised, AVX2 where the CPU has it); the flagged points (well under
/// 1 %) are then evaluated exactly, and the closest point takes each pixel.
pub fn project(scan: &Scan, spec: &RangeSpec) -> RangeImage {
    super::fastmath::vectorised(
        #[inline(always)]
        || project_impl::<true>(scan, spec),
    )
}

/// The pixel (row, col) of every point, exactly as [`project`]'s `point_pixel` (the same pass),
/// without the depths and the pixels' owners: what `stats` counts.
pub fn pixels(scan: &Scan, spec: &RangeSpec) -> Vec<[i32; 2]> {
    super::fastmath::vectorised(
        #[inline(always)]
        || project_impl::<false>(scan, spec).point_pixel,
    )
}

/// Points per block of the projection's loops.
pub const BLOCK: usize = 256;

/// The inclination pixels of one block of at most [`BLOCK`] points (`x`, `y`, `z` of equal
/// length): their rows and columns, and with `DEPTH` their depths into `d` (else `d` is scratch), floored and clamped, exactly as [`project`] places
/// them (it runs this block by block). The rows are those of the inclination; with `ring_rows`
/// they are left unchecked, as the caller replaces them by the ring column's. Must run under
/// [`super::fastmath::vectorised`] to use the wide vectors.
#[inline(always)]
pub fn block_pixels<const DEPTH: bool>(
    c: &Consts,
    ring_rows: bool,
    (x, y, z): (&[f32], &[f32], &[f32]),
    d: &mut [f32; BLOCK],
    rows: &mut [i32; BLOCK],
    cols: &mut [i32; BLOCK],
) {
    let m = x.len().min(y.len()).min(z.len()).min(BLOCK);
    let (wmax, hmax) = ((c.width - 1) as i32, (c.height - 1) as i32);
    let (mut colf, mut rowf, mut near) = ([0f32; BLOCK], [0f32; BLOCK], [0i32; BLOCK]);
    let points = x[..m].iter().zip(&y[..m]).zip(&z[..m]);
    for ((((x, y), z), d), (cf, rf)) in points
        .zip(d.iter_mut())
        .zip(colf.iter_mut().zip(rowf.iter_mut()))
    {
        let rho2 = x * x + y * y;
        if DEPTH {
            *d = (rho2 + z * z).sqrt();
        }
        *cf = c.col_estimate(*x, *y);
        *rf = c.row_estimate(*z, rho2.sqrt());
    }
    // whole blocks, one plain array per value: the loop vectorises (lanes past `m` are unused)
    for j in 0..BLOCK {
        let (fc, nc) = floor_near(colf[j], c.col_margin);
        let (fr, nr) = floor_near(rowf[j], c.row_margin);
        cols[j] = fc.clamp(0, wmax);
        rows[j] = fr.clamp(0, hmax);
        near[j] = (nc | (nr & !ring_rows)) as i32;
    }
    // the exact formulas for the flagged points (well under 1 %)
    if any_flagged(&near[..m], 1) {
        for j in (0..m).filter(|&j| near[j] != 0) {
            if !DEPTH {
                // as above, in the same order of operations
                d[j] = (x[j] * x[j] + y[j] * y[j] + z[j] * z[j]).sqrt();
            }
            rows[j] = c.row_exact_index(z[j], d[j]);
            cols[j] = c.col_exact_index(x[j], y[j]);
        }
    }
}

/// The projection; with `OWNERS` false only `point_pixel` is filled (`depth` and `index` empty).
#[inline(always)]
fn project_impl<const OWNERS: bool>(scan: &Scan, spec: &RangeSpec) -> RangeImage {
    let c = Consts::new(spec);
    let n = scan.len();
    let (h, w) = (spec.height, spec.width);
    let ring_rows = spec.rows == Rows::Ring;
    // filled block by block, never zeroed
    let mut depth: Vec<f32> = Vec::with_capacity(if OWNERS { n } else { 0 });
    let mut point_pixel: Vec<[i32; 2]> = Vec::with_capacity(n);
    let mut owner = vec![u64::MAX; if OWNERS { h * w } else { 0 }];
    let mut d = [0f32; BLOCK];
    let (mut rows, mut cols) = ([0i32; BLOCK], [0i32; BLOCK]);
    for base in (0..n).step_by(BLOCK) {
        let m = BLOCK.min(n - base);
        let xyz = (
            &scan.x[base..base + m],
            &scan.y[base..base + m],
            &scan.z[base..base + m],
        );
        block_pixels::<OWNERS>(&c, ring_rows, xyz, &mut d, &mut rows, &mut cols);
        if ring_rows {
            let ring = scan.ring.as_deref().map(|r| &r[base..base + m]);
            for (j, row) in rows[..m].iter_mut().enumerate() {
                let r = ring.map_or(0, |r| r[j] as i64);
                *row = spec.ring_order.row(r, h);
            }
        }
        point_pixel.extend(rows[..m].iter().zip(&cols[..m]).map(|(&r, &col)| [r, col]));
        if !OWNERS {
            continue;
        }
        depth.extend_from_slice(&d[..m]);
        // the block's points claim their pixels while they are in cache. A pixel keeps the least
        // (depth bits, index) key: depths are >= 0, so their bits order like the depths, and at
        // equal depth the lowest index wins
        for j in 0..m {
            let key = (d[j].to_bits() as u64) << 32 | (base + j) as u64;
            let slot = &mut owner[rows[j] as usize * w + cols[j] as usize];
            *slot = (*slot).min(key);
        }
    }
    let index = owner
        .iter()
        .map(|&k| if k == u64::MAX { -1 } else { k as u32 as i32 })
        .collect();
    RangeImage {
        height: h,
        width: w,
        point_pixel,
        depth,
        index,
    }
}

impl RangeImage {
    /// The [5, H, W] image: range, x, y, z, intensity; −1 where empty.
    pub fn channels(&self, scan: &Scan) -> Vec<f32> {
        super::fastmath::vectorised(
            #[inline(always)]
            || self.channels_impl(scan),
        )
    }
    #[inline(always)]
    fn channels_impl(&self, scan: &Scan) -> Vec<f32> {
        let hw = self.height * self.width;
        assert_eq!(self.index.len(), hw);
        let mut out: Vec<f32> = Vec::with_capacity(5 * hw);
        let spare = &mut out.spare_capacity_mut()[..5 * hw];
        let (r, rest) = spare.split_at_mut(hw);
        let (x, rest) = rest.split_at_mut(hw);
        let (y, rest) = rest.split_at_mut(hw);
        let (z, i) = rest.split_at_mut(hw);
        let planes = r
            .iter_mut()
            .zip(x.iter_mut())
            .zip(y.iter_mut().zip(z.iter_mut()))
            .zip(i.iter_mut());
        // one pass over the pixels, five planes; an empty pixel's index (−1) is out of bounds
        for ((((r, x), (y, z)), i), &o) in planes.zip(&self.index) {
            let o = o as usize;
            r.write(self.depth.get(o).copied().unwrap_or(-1.0));
            x.write(scan.x.get(o).copied().unwrap_or(-1.0));
            y.write(scan.y.get(o).copied().unwrap_or(-1.0));
            z.write(scan.z.get(o).copied().unwrap_or(-1.0));
            i.write(scan.intensity.get(o).copied().unwrap_or(-1.0));
        }
        // SAFETY: the loop wrote all 5·hw elements: five planes of hw, zipped with the hw pixels
        unsafe { out.set_len(5 * hw) };
        out
    }
    /// Per-pixel values of a per-point array; `empty` where no point.
    pub fn gather<T: Copy>(&self, per_point: &[T], empty: T) -> Vec<T> {
        // an empty pixel's index (−1) is out of bounds
        let value = |&o: &i32| per_point.get(o as usize).copied().unwrap_or(empty);
        self.index.iter().map(value).collect()
    }
    /// The number of pixels a point owns (those not empty).
    pub fn filled(&self) -> usize {
        self.index.iter().filter(|&&o| o >= 0).count()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    fn kitti() -> RangeSpec {
        crate::input::presets::range(crate::core::kind::Kind::SemanticKitti)
    }
    fn px(x: f32, y: f32, z: f32) -> [i32; 2] {
        let scan = Scan {
            x: vec![x],
            y: vec![y],
            z: vec![z],
            intensity: vec![0.0],
            ..Default::default()
        };
        project(&scan, &kitti()).point_pixel[0]
    }
    #[test]
    fn golden_pixels() {
        // issue #3 golden facts with 64×2048 and +3°/−25°
        assert_eq!(px(10.0, 0.0, 0.0), [6, 1024]);
        assert_eq!(px(0.0, 10.0, 0.0)[1], 512);
        assert_eq!(px(-10.0, -0.0, 0.0)[1], 2047);
        assert_eq!(px(-10.0, 0.0, 0.0)[1], 0);
        // far above and below the FOV: clamped, not dropped
        assert_eq!(px(1.0, 0.0, 10.0)[0], 0);
        assert_eq!(px(1.0, 0.0, -10.0)[0], 63);
    }
    fn synth(kind: crate::core::kind::Kind) -> Scan {
        let opts = crate::synth::SynthOptions {
            kind,
            sequences: 1,
            scans_per_sequence: 1,
            seed: 3,
            columns: None,
        };
        crate::synth::synth_scan(&opts, &crate::synth::sequence_scene(&opts, 0), 0, 0)
    }
    /// The reference formulas for every point, then the closest point per pixel (lowest index at
    /// equal depth), without estimates, blocks or keys.
    fn naive(scan: &Scan, spec: &RangeSpec) -> RangeImage {
        use std::f32::consts::PI;
        let c = Consts::new(spec);
        let (h, w) = (spec.height, spec.width);
        let mut img = RangeImage {
            height: h,
            width: w,
            point_pixel: vec![],
            depth: vec![],
            index: vec![-1; h * w],
        };
        for i in 0..scan.len() {
            let (x, y, z) = (scan.x[i], scan.y[i], scan.z[i]);
            let depth = (x * x + y * y + z * z).sqrt();
            let col = (0.5f32 * (-atan2_f32(y, x) / PI + 1.0f32) * c.w).floor();
            let pitch = asin_f32(z / (depth + 1e-8f32));
            let row = match spec.rows {
                Rows::Inclination => clamp_index(
                    ((1.0f32 - (pitch + c.fov_down_abs) / c.fov) * c.h).floor(),
                    h,
                ),
                Rows::Ring => {
                    let ring = scan.ring.as_ref().unwrap()[i] as i64;
                    let row = match spec.ring_order {
                        RingOrder::BottomFirst => h as i64 - 1 - ring,
                        RingOrder::TopFirst => ring,
                    };
                    row.clamp(0, h as i64 - 1) as i32
                }
            };
            img.point_pixel.push([row, clamp_index(col, w)]);
            img.depth.push(depth);
        }
        for (i, px) in img.point_pixel.iter().enumerate() {
            let slot = &mut img.index[px[0] as usize * w + px[1] as usize];
            if *slot < 0 || img.depth[i] < img.depth[*slot as usize] {
                *slot = i as i32;
            }
        }
        img
    }
    #[test]
    fn projection_equals_the_reference_formulas_in_wide_and_baseline_builds() {
        use crate::core::kind::Kind;
        for kind in [Kind::SemanticKitti, Kind::NuScenes] {
            let scan = synth(kind);
            let spec = crate::input::presets::range(kind);
            let want = naive(&scan, &spec);
            let wide = project(&scan, &spec);
            let base = crate::geometry::fastmath::with_baseline(|| project(&scan, &spec));
            assert!(wide.filled() > scan.len() / 4, "{kind:?}");
            assert_eq!(wide, want, "{kind:?}");
            assert_eq!(base, want, "{kind:?}");
            assert_eq!(pixels(&scan, &spec), want.point_pixel, "{kind:?}");
            let base_pixels = crate::geometry::fastmath::with_baseline(|| pixels(&scan, &spec));
            assert_eq!(base_pixels, want.point_pixel, "{kind:?}");
            let base_channels = crate::geometry::fastmath::with_baseline(|| base.channels(&scan));
            let channels = wide.channels(&scan);
            assert_eq!(channels, base_channels);
            let cols = [&want.depth, &scan.x, &scan.y, &scan.z, &scan.intensity];
            let plain: Vec<f32> = cols
                .iter()
                .flat_map(|col| {
                    let value = |&o: &i32| if o < 0 { -1.0 } else { col[o as usize] };
                    want.index.iter().map(value)
                })
                .collect();
            assert_eq!(channels, plain);
        }
        let scan = synth(Kind::SemanticKitti);
        let areas = |s: &Scan| {
            crate::geometry::areas::areas(s, 5, crate::geometry::areas::PitchRange::SEMANTICKITTI)
        };
        assert_eq!(
            areas(&scan),
            crate::geometry::fastmath::with_baseline(|| areas(&scan))
        );
        let vs = crate::input::presets::voxel(Kind::SemanticKitti);
        let cells = |s: &Scan| crate::geometry::voxel::cells(&s.x, &s.y, &s.z, &vs);
        assert_eq!(
            cells(&scan),
            crate::geometry::fastmath::with_baseline(|| cells(&scan))
        );
    }
    #[test]
    fn ring_rows_follow_the_ring_order() {
        // three points straight ahead on rings 0, 1 and 2 of a 4-beam image
        let scan = Scan {
            x: vec![10.0, 11.0, 12.0],
            y: vec![0.0; 3],
            z: vec![0.0; 3],
            intensity: vec![0.0; 3],
            ring: Some(vec![0, 1, 2]),
            ..Default::default()
        };
        let mut spec = RangeSpec {
            height: 4,
            width: 8,
            fov_up: 10.0,
            fov_down: -10.0,
            rows: Rows::Ring,
            ring_order: RingOrder::BottomFirst,
        };
        let rows = |s: &RangeSpec| -> Vec<i32> {
            project(&scan, s).point_pixel.iter().map(|p| p[0]).collect()
        };
        assert_eq!(rows(&spec), [3, 2, 1], "Velodyne: ring 0 is the bottom row");
        spec.ring_order = RingOrder::TopFirst;
        assert_eq!(rows(&spec), [0, 1, 2], "Ouster: ring 0 is the top row");
        assert_eq!(RingOrder::TopFirst.row(9, 4), 3, "clamped");
    }
    #[test]
    fn closest_point_wins_and_ties_go_to_the_lowest_index() {
        let scan = Scan {
            x: vec![20.0, 10.0, 10.0, 30.0],
            y: vec![0.0; 4],
            z: vec![0.0; 4],
            intensity: vec![0.0; 4],
            ..Default::default()
        };
        let img = project(&scan, &kitti());
        assert_eq!(img.index[6 * 2048 + 1024], 1);
        assert_eq!(img.filled(), 1);
    }
}
