//! Range projection, exactly as semantic-kitti-api's `LaserScan.do_range_projection` computes it:
//! in f32, in the same order of operations, so that every point lands in the same pixel.
//!
//! depth = ‖(x, y, z)‖; yaw = −atan2(y, x); pitch = asin(z / depth);
//! col = floor(0.5·(yaw/π + 1)·W), row = floor((1 − (pitch + |fov_down|)/fov)·H), both clamped.
//! The closest point owns its pixel; at equal depth the lowest point index wins. Unlike the
//! reference, the pixel owned by point 0 is not marked empty (its `proj_mask = proj_idx > 0`).
//!
//! atan2 and asin are evaluated correctly rounded to f32 (in f64, rounded once), as numpy's own
//! float32 loops give them at pixel level; a platform's `atan2f` may be an ulp off, enough to move a
//! boundary point one column (glibc's does on one point of the real SemanticKITTI scan).

use crate::scan::Scan;

/// How rows are chosen.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Rows {
    /// from the inclination and the vertical FOV (semantic-kitti-api)
    Inclination,
    /// from the ring column: row = H − 1 − ring (nuScenes: 31 − ring)
    Ring,
}

/// Range image geometry.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct RangeSpec {
    pub height: usize,
    pub width: usize,
    /// degrees, e.g. 3.0
    pub fov_up: f64,
    /// degrees, e.g. -25.0
    pub fov_down: f64,
    pub rows: Rows,
}

/// The projection of one scan.
#[derive(Clone, Debug, PartialEq)]
pub struct RangeImage {
    pub height: usize,
    pub width: usize,
    /// (row, col) of every point, out-of-FOV points clamped into the image
    pub point_pixel: Vec<[i32; 2]>,
    /// depth of every point (f32, as the reference computes it)
    pub depth: Vec<f32>,
    /// H×W: index of the point owning each pixel, −1 where empty
    pub index: Vec<i32>,
}

/// Pixel of one point under semantic-kitti-api's f32 formulas (rows by inclination).
#[inline]
pub fn pixel(x: f32, y: f32, z: f32, spec: &RangeSpec, consts: &Consts) -> ([i32; 2], f32) {
    let depth = ((x * x + y * y) + z * z).sqrt();
    let yaw = -atan2_f32(y, x);
    let pitch = asin_f32(z / (depth + 1e-8f32));
    let proj_x = 0.5f32 * (yaw / std::f32::consts::PI + 1.0f32) * consts.w;
    let proj_y = (1.0f32 - (pitch + consts.fov_down_abs) / consts.fov) * consts.h;
    let col = clamp_floor(proj_x, spec.width);
    let row = clamp_floor(proj_y, spec.height);
    ([row, col], depth)
}

/// atan2 correctly rounded to f32.
#[inline]
pub fn atan2_f32(y: f32, x: f32) -> f32 {
    (y as f64).atan2(x as f64) as f32
}

/// asin correctly rounded to f32.
#[inline]
pub fn asin_f32(v: f32) -> f32 {
    (v as f64).asin() as f32
}

#[inline]
fn clamp_floor(v: f32, n: usize) -> i32 {
    // numpy: floor, minimum(n - 1), maximum(0); NaN (impossible for finite points) maps to 0
    let f = v.floor();
    if f.is_nan() {
        0
    } else {
        f.clamp(0.0, (n - 1) as f32) as i32
    }
}

/// Constants of the formulas, rounded to f32 where numpy rounds them.
#[derive(Clone, Copy, Debug)]
pub struct Consts {
    pub w: f32,
    pub h: f32,
    pub fov_down_abs: f32,
    pub fov: f32,
}

impl Consts {
    pub fn new(spec: &RangeSpec) -> Self {
        // the reference computes these as Python floats (f64); numpy casts them to f32 when
        // they meet the f32 arrays
        let up = spec.fov_up / 180.0 * std::f64::consts::PI;
        let down = spec.fov_down / 180.0 * std::f64::consts::PI;
        let fov = down.abs() + up.abs();
        Consts {
            w: spec.width as f32,
            h: spec.height as f32,
            fov_down_abs: down.abs() as f32,
            fov: fov as f32,
        }
    }
}

/// Projects a scan into a range image.
pub fn project(scan: &Scan, spec: &RangeSpec) -> RangeImage {
    let consts = Consts::new(spec);
    let n = scan.len();
    let (h, w) = (spec.height, spec.width);
    let mut point_pixel = Vec::with_capacity(n);
    let mut depth = Vec::with_capacity(n);
    for i in 0..n {
        let (mut px, d) = pixel(scan.x[i], scan.y[i], scan.z[i], spec, &consts);
        if spec.rows == Rows::Ring {
            let ring = scan.ring.as_ref().map_or(0, |r| r[i] as i64);
            px[0] = (h as i64 - 1 - ring).clamp(0, h as i64 - 1) as i32;
        }
        point_pixel.push(px);
        depth.push(d);
    }
    let mut index = vec![-1i32; h * w];
    for (i, px) in point_pixel.iter().enumerate() {
        let slot = &mut index[px[0] as usize * w + px[1] as usize];
        if *slot < 0 || depth[i] < depth[*slot as usize] {
            *slot = i as i32;
        }
    }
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
        let hw = self.height * self.width;
        let mut out = vec![-1f32; 5 * hw];
        for (p, &owner) in self.index.iter().enumerate() {
            if owner >= 0 {
                let i = owner as usize;
                out[p] = self.depth[i];
                out[hw + p] = scan.x[i];
                out[2 * hw + p] = scan.y[i];
                out[3 * hw + p] = scan.z[i];
                out[4 * hw + p] = scan.intensity[i];
            }
        }
        out
    }
    /// Per-pixel values of a per-point array; `empty` where no point.
    pub fn gather<T: Copy>(&self, per_point: &[T], empty: T) -> Vec<T> {
        self.index
            .iter()
            .map(|&o| if o >= 0 { per_point[o as usize] } else { empty })
            .collect()
    }
    pub fn filled(&self) -> usize {
        self.index.iter().filter(|&&o| o >= 0).count()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    fn kitti() -> RangeSpec {
        RangeSpec {
            height: 64,
            width: 2048,
            fov_up: 3.0,
            fov_down: -25.0,
            rows: Rows::Inclination,
        }
    }
    fn px(x: f32, y: f32, z: f32) -> [i32; 2] {
        pixel(x, y, z, &kitti(), &Consts::new(&kitti())).0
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
