//! LaserMix's partition of a scan: n + 1 inclination bounds evenly spaced from up to down (numpy's
//! linspace, in radians as mmdet3d spaces them), the area of every point (pitch clamped into [down + 1e-5, up − 1e-5] rad; area i =
//! (`b[i+1]`, `b[i]`], 0 at the top), and equal azimuth sectors from −π.
//!
//! The area of a point is decided by comparing z with tan(b)·ρ, and only points whose z/ρ lies
//! within a relative 1e-5 of tan(b) go through the exact pitch ([`pitch_f32`]): the result is the
//! reference's, at a fraction of its cost.

use super::angles::{azimuth, inclination, rho};
use super::fastmath::{any_flagged, fast_atan2, floor_near, ATAN2_MAX_ERR};
use crate::core::scan::Scan;

/// LaserMix's pitch range in degrees: the inclination of its top bound (`up`) and of its bottom
/// bound (`down`), in the order `--pitch UP,DOWN` and mmdet3d's `pitch_angles` reversed name
/// them. A range is valid when −90 < down < up < 90 ([`PitchRange::new`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PitchRange {
    /// the top bound, degrees
    pub up: f64,
    /// the bottom bound, degrees
    pub down: f64,
}

impl PitchRange {
    /// SemanticKITTI's range in LaserMix's configs: +3° to −25°.
    pub const SEMANTICKITTI: PitchRange = PitchRange {
        up: 3.0,
        down: -25.0,
    };
    /// The range from `up` down to `down`, when −90 < `down` < `up` < 90 (an inclination is
    /// within ±90°: a bound beyond would put points in areas the rule does not give them).
    pub fn new(up: f64, down: f64) -> Option<PitchRange> {
        (-90.0 < down && down < up && up < 90.0).then_some(PitchRange { up, down })
    }
}

/// numpy's `linspace(up, down, n + 1)`, in degrees.
pub fn bounds_deg(n: usize, pitch: PitchRange) -> Vec<f64> {
    let PitchRange { up, down } = pitch;
    let step = (down - up) / n as f64;
    let mut b: Vec<f64> = (0..=n).map(|i| i as f64 * step + up).collect();
    b[n] = down;
    b
}

/// The bounds in radians as the reference compares them: mmdet3d's LaserMix converts the range
/// to radians first (`pitch_angles[1] / 180 * np.pi`) and spaces the bounds there
/// (`np.linspace(up, down, n + 1)`), and torch compares them in f32. Spacing in degrees and
/// converting each bound rounds differently: for 28 areas over +3°/−25° one f32 bound moves by
/// one ulp.
pub fn bounds_rad(n: usize, pitch: PitchRange) -> Vec<f32> {
    let rad = |d: f64| d / 180.0 * std::f64::consts::PI;
    let (up, down) = (rad(pitch.up), rad(pitch.down));
    let step = (down - up) / n as f64;
    let mut b: Vec<f64> = (0..=n).map(|i| i as f64 * step + up).collect();
    b[n] = down;
    b.into_iter().map(|b| b as f32).collect()
}

/// The exact pitch of the reference: the [`inclination`] (ρ = sqrt(x² + y²) in f32, atan2
/// correctly rounded to f32), clamped into [lo, hi].
#[inline]
pub fn pitch_f32(x: f32, y: f32, z: f32, lo: f32, hi: f32) -> f32 {
    inclination(x, y, z).clamp(lo, hi)
}

/// Area index (0 = top) of every point for `n` areas between `down` and `up` degrees (n < 128).
pub fn areas(scan: &Scan, n: usize, pitch: PitchRange) -> Vec<u8> {
    super::fastmath::vectorised(
        #[inline(always)]
        || areas_impl(scan, n, pitch),
    )
}

#[inline(always)]
fn areas_impl(scan: &Scan, n: usize, pitch: PitchRange) -> Vec<u8> {
    let bands = Bands::new(n, pitch);
    let mut out = vec![0u8; scan.len()];
    for (k, block) in out.chunks_mut(Bands::BLOCK).enumerate() {
        let (base, m) = (k * Bands::BLOCK, block.len());
        let xyz = (
            &scan.x[base..base + m],
            &scan.y[base..base + m],
            &scan.z[base..base + m],
        );
        bands.block(xyz, block);
    }
    out
}

/// LaserMix's rule for `n` areas between `down` and `up` degrees, prepared once: [`areas`] runs
/// it over a scan, the fused pass of `stats` over its blocks of points.
pub struct Bands {
    n: usize,
    /// the bounds in radians (f32), the clamp [lo, hi], and (tan(b) − margin, tan(b) + margin)
    /// of the inner bounds
    rad: Vec<f32>,
    lo: f32,
    hi: f32,
    tans: Vec<(f32, f32)>,
}

impl Bands {
    /// The most points [`Bands::block`] takes at once.
    pub const BLOCK: usize = 512;

    /// The rule for `n` areas over `pitch`; panics unless `n` is 1 to 127.
    pub fn new(n: usize, pitch: PitchRange) -> Bands {
        assert!((1..128).contains(&n), "1 to 127 areas");
        let rad = bounds_rad(n, pitch);
        // a point whose z/ρ lies within a relative MARGIN of tan(b) (f32 rounding of the
        // quotient, of tan(b) and of atan2 are ~1e-7) is decided by the exact rule instead
        const MARGIN: f32 = 1e-5;
        let tans = rad[1..n]
            .iter()
            .map(|r| {
                let t = (*r as f64).tan() as f32;
                let margin = MARGIN * t.abs() + 1e-30;
                (t - margin, t + margin)
            })
            .collect();
        Bands {
            n,
            rad,
            lo: (pitch.down / 180.0 * std::f64::consts::PI + 1e-5) as f32,
            hi: (pitch.up / 180.0 * std::f64::consts::PI - 1e-5) as f32,
            tans,
        }
    }

    /// The area of each point of a block of at most [`Bands::BLOCK`] (`x`, `y`, `z` and `out` of
    /// one length) into `out`. Must run under [`super::fastmath::vectorised`] for the wide vectors.
    #[inline(always)]
    pub fn block(&self, (x, y, z): (&[f32], &[f32], &[f32]), out: &mut [u8]) {
        // pitch <= b  <=>  z/ρ <= tan(b), since atan2(z, ρ) rises with z/ρ for ρ >= 0; the clamp
        // into [lo, hi] moves no point across an interior bound. Each point counts the bounds it
        // lies surely below (z/ρ <= tan(b) − margin) and those it may lie below (<= tan(b) +
        // margin): where the two counts agree no bound is close and they are its area; where they
        // differ (bit 7 marks it), or z/ρ is NaN (ρ = z = 0), the exact pitch decides.
        const UNSURE: u8 = 0x80;
        let m = out.len().min(Self::BLOCK);
        let (x, y, z, out) = (&x[..m], &y[..m], &z[..m], &mut out[..m]);
        let mut slope = [0f32; Self::BLOCK];
        for (((s, x), y), z) in slope.iter_mut().zip(x).zip(y).zip(z) {
            *s = z / rho(*x, *y);
        }
        let (slope, mut below, mut maybe) = (&slope[..m], [0u32; Self::BLOCK], [0u32; Self::BLOCK]);
        for &(lo, hi) in &self.tans {
            for ((b, u), &s) in below[..m].iter_mut().zip(&mut maybe[..m]).zip(slope) {
                *b += u32::from(s <= lo);
                *u += u32::from(s <= hi);
            }
        }
        for (((o, &b), &u), &s) in out.iter_mut().zip(&below[..m]).zip(&maybe[..m]).zip(slope) {
            *o = b as u8 | (u8::from(b != u || s.is_nan()) << 7);
        }
        if !any_flagged(out, UNSURE) {
            return;
        }
        let inner = &self.rad[1..self.n];
        for (j, o) in out.iter_mut().enumerate() {
            if *o & UNSURE != 0 {
                let p = pitch_f32(x[j], y[j], z[j], self.lo, self.hi);
                *o = inner.iter().filter(|&&r| p <= r).count() as u8;
            }
        }
    }
}

/// The azimuth sector (0..sectors) of every point: yaw = atan2(y, x) from −π, equal sectors.
pub fn sectors(scan: &Scan, sectors: usize) -> Vec<u16> {
    super::fastmath::vectorised(
        #[inline(always)]
        || {
            let rule = Sectors::new(sectors);
            let mut out = vec![0u16; scan.len()];
            for (k, block) in out.chunks_mut(Sectors::BLOCK).enumerate() {
                let (base, m) = (k * Sectors::BLOCK, block.len());
                rule.block((&scan.x[base..base + m], &scan.y[base..base + m]), block);
            }
            out
        },
    )
}

/// The sector (0..sectors) of one azimuth `yaw` (radians, [`azimuth`]): equal sectors from −π.
#[inline]
pub fn sector_of(yaw: f32, sectors: usize) -> u16 {
    let w = std::f64::consts::TAU / sectors as f64;
    (((yaw as f64 + std::f64::consts::PI) / w).floor() as i64).clamp(0, sectors as i64 - 1) as u16
}

/// [`sector_of`] of the [`azimuth`] of blocks of points, fast: the sector is estimated from the
/// bounded [`fast_atan2`], and a point whose estimate lies within a safe margin of a sector
/// boundary (well under 1 %) is given [`sector_of`] of its exact azimuth, so that every sector is
/// the exact rule's.
pub struct Sectors {
    m: usize,
    /// sectors per radian, and how close to a boundary the estimate must not come: the atan2
    /// estimate's error bound in sectors, plus f32 rounding of the estimate and of the exact yaw
    scale: f32,
    margin: f32,
}

impl Sectors {
    /// The most points [`Sectors::block`] takes at once.
    pub const BLOCK: usize = 512;

    /// The rule for `m` equal sectors; panics unless `m` is 1 to 32767.
    pub fn new(m: usize) -> Sectors {
        assert!((1..1 << 15).contains(&m), "1 to 32767 sectors");
        let scale = (m as f64 / std::f64::consts::TAU) as f32;
        Sectors {
            m,
            scale,
            margin: scale * ATAN2_MAX_ERR + m as f32 * 8.0 * f32::EPSILON,
        }
    }

    /// The sector of each point of a block of at most [`Sectors::BLOCK`] (`x`, `y` and `out` of
    /// one length) into `out`. Must run under [`super::fastmath::vectorised`] for the wide vectors.
    #[inline(always)]
    pub fn block(&self, (x, y): (&[f32], &[f32]), out: &mut [u16]) {
        const UNSURE: u16 = 0x8000;
        let m = out.len().min(Self::BLOCK);
        let (x, y, out) = (&x[..m], &y[..m], &mut out[..m]);
        let last = self.m as i32 - 1;
        for ((o, &x), &y) in out.iter_mut().zip(x).zip(y) {
            let v = (fast_atan2(y, x) + std::f32::consts::PI) * self.scale;
            let (f, near) = floor_near(v, self.margin);
            *o = f.clamp(0, last) as u16 | (u16::from(near) << 15);
        }
        if !any_flagged(out, UNSURE) {
            return;
        }
        for (j, o) in out.iter_mut().enumerate() {
            if *o & UNSURE != 0 {
                *o = sector_of(azimuth(x[j], y[j]), self.m);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn bounds_for_four_areas() {
        assert_eq!(
            bounds_deg(4, PitchRange::SEMANTICKITTI),
            vec![3.0, -4.0, -11.0, -18.0, -25.0]
        );
    }
    #[test]
    fn bounds_are_spaced_in_radians_as_mmdet3d_spaces_them() {
        // numpy 2.4.6: np.linspace(3 / 180 * np.pi, -25 / 180 * np.pi, 29).astype(np.float32)[3]
        // is -6.938894e-18 (bits 0xa3000000), where spacing in degrees gives 0° exactly: a
        // return at z = 0 is above that bound in mmdet3d's LaserMix, in area 2 of 28
        let rad = bounds_rad(28, PitchRange::SEMANTICKITTI);
        assert_eq!(rad[3].to_bits(), 0xa300_0000);
        assert_eq!(bounds_deg(28, PitchRange::SEMANTICKITTI)[3], 0.0);
        let mut scan = Scan::default();
        for (x, z) in [(10.0, 0.0), (10.0, -1e-6), (10.0, 1e-6)] {
            scan.x.push(x);
            scan.y.push(0.0);
            scan.z.push(z);
            scan.intensity.push(0.0);
        }
        assert_eq!(areas(&scan, 28, PitchRange::SEMANTICKITTI), [2, 3, 2]);
    }
    #[test]
    fn fast_areas_equal_the_exact_rule_on_random_points() {
        // both presets (nuScenes' n = 4 has a bound at exactly 0°), every n the CLI offers by default
        let mut rng = crate::core::rng::Rng::new(7);
        let mut scan = Scan::default();
        for k in 0..200_000 {
            let rho = rng.range(0.0, 80.0) as f32;
            let a = rng.range(-std::f64::consts::PI, std::f64::consts::PI);
            scan.x.push(rho * a.cos() as f32);
            scan.y.push(rho * a.sin() as f32);
            let z = match k % 3 {
                0 => rng.range(-40.0, 20.0) as f32,
                1 => (rho as f64 * rng.range(-0.6, 0.3)) as f32,
                _ => 0.0,
            };
            scan.z.push(z);
            scan.intensity.push(0.0);
        }
        for (down, up) in [(-25.0, 3.0), (-30.0, 10.0)] {
            let (lo, hi) = (
                (f64::to_radians(down) + 1e-5) as f32,
                (f64::to_radians(up) - 1e-5) as f32,
            );
            for n in 2..=8 {
                let rad = bounds_rad(n, PitchRange { up, down });
                let fast = areas(&scan, n, PitchRange { up, down });
                for (i, &f) in fast.iter().enumerate() {
                    let p = pitch_f32(scan.x[i], scan.y[i], scan.z[i], lo, hi);
                    let exact = rad[1..n].iter().filter(|&&r| p <= r).count() as u8;
                    assert_eq!(f, exact, "n = {n}, point {i}");
                }
            }
        }
    }
    #[test]
    fn fast_sectors_equal_the_exact_rule_near_every_boundary() {
        // random points, and points on and a few ulps beside every boundary of 1…12 and 360 sectors
        let counts: Vec<usize> = (1..=12).chain([360]).collect();
        let mut rng = crate::core::rng::Rng::new(11);
        let mut scan = Scan::default();
        let mut push = |x: f32, y: f32| {
            scan.x.push(x);
            scan.y.push(y);
        };
        for _ in 0..100_000 {
            push(rng.range(-80.0, 80.0) as f32, rng.range(-80.0, 80.0) as f32);
        }
        for &m in &counts {
            for k in 0..=m {
                let a = -std::f64::consts::PI + k as f64 * std::f64::consts::TAU / m as f64;
                for rho in [0.5f64, 10.0, 70.0] {
                    let (x, mut y) = ((rho * a.cos()) as f32, (rho * a.sin()) as f32);
                    let mut x2 = x;
                    push(x, y);
                    for _ in 0..4 {
                        y = y.next_up();
                        x2 = x2.next_down();
                        push(x, y);
                        push(x2, (rho * a.sin()) as f32);
                    }
                }
            }
        }
        for (x, y) in [
            (-3.0, 0.0),
            (-3.0, -0.0),
            (0.0, 2.0),
            (0.0, -2.0),
            (5.0, 0.0),
        ] {
            push(x, y);
        }
        for &m in &counts {
            let fast = sectors(&scan, m);
            let base = crate::geometry::fastmath::with_baseline(|| sectors(&scan, m));
            for (i, (&f, &b)) in fast.iter().zip(&base).enumerate() {
                let exact = sector_of(azimuth(scan.x[i], scan.y[i]), m);
                assert_eq!((f, b), (exact, exact), "m = {m}, point {i}");
            }
        }
    }
    #[test]
    fn fast_areas_equal_the_exact_rule_near_every_bound() {
        // points placed on, just above and just below each bound, and far outside the range
        let b = bounds_deg(5, PitchRange::SEMANTICKITTI);
        let mut scan = Scan::default();
        for &deg in &b {
            for d in [-1e-4, -1e-6, 0.0, 1e-6, 1e-4] {
                let r = (deg + d).to_radians();
                for rho in [0.5f64, 10.0, 70.0] {
                    scan.x.push((rho * 0.6) as f32);
                    scan.y.push((rho * 0.8) as f32);
                    scan.z.push((rho * r.tan()) as f32);
                    scan.intensity.push(0.0);
                }
            }
        }
        for (x, y, z) in [
            (1.0, 0.0, 5.0),
            (1.0, 0.0, -5.0),
            (0.0, 0.0, 0.0),
            (0.0, 0.0, 1.0),
        ] {
            scan.x.push(x);
            scan.y.push(y);
            scan.z.push(z);
            scan.intensity.push(0.0);
        }
        let fast = areas(&scan, 5, PitchRange::SEMANTICKITTI);
        let rad = bounds_rad(5, PitchRange::SEMANTICKITTI);
        let (lo, hi) = (
            (-25f64.to_radians() + 1e-5) as f32,
            (3f64.to_radians() - 1e-5) as f32,
        );
        for (i, &f) in fast.iter().enumerate() {
            let p = pitch_f32(scan.x[i], scan.y[i], scan.z[i], lo, hi);
            let exact = (0..5).find(|&k| p > rad[k + 1] && p <= rad[k]).unwrap() as u8;
            assert_eq!(f, exact, "point {i}");
        }
    }
}
