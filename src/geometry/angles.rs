//! The angles of a point, as the references compute them in f32: atan2 and asin correctly rounded
//! (evaluated in f64, rounded once, as numpy's float32 loops give them at pixel level), the
//! inclination (pitch) of a beam and the azimuth (yaw) of a point.
//!
//! A platform's `atan2f` may be an ulp off, enough to move a boundary point one pixel, cell or area
//! (glibc's does on one point of the real SemanticKITTI scan); these never are.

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

/// The horizontal distance ρ = sqrt(x² + y²) of a point, in f32 as mmdet3d's transform computes
/// it (the inclination's, the radius partition's).
#[inline(always)]
pub fn rho(x: f32, y: f32) -> f32 {
    (x * x + y * y).sqrt()
}

/// Inclination (pitch) of a point in radians, as LaserMix (mmdet3d's transform) defines it:
/// atan2(z, ρ) with ρ = [`rho`] and the atan2 correctly rounded to f32.
#[inline]
pub fn inclination(x: f32, y: f32, z: f32) -> f32 {
    atan2_f32(z, rho(x, y))
}

/// Azimuth (yaw) of a point in radians, in [−π, π]: atan2(y, x) correctly rounded to f32.
#[inline]
pub fn azimuth(x: f32, y: f32) -> f32 {
    atan2_f32(y, x)
}
