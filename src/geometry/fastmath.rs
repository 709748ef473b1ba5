//! Fast angle evaluation that keeps exact results: a polynomial atan2 whose error is bounded, and
//! a floor that falls back to the exact (correctly rounded) evaluation whenever the fast value is
//! within a safe margin of an integer. Pixels, cells and areas are therefore bit-identical to the
//! exact formulas while most points never call libm.

/// Upper bound of |fast_atan2 − atan2| in radians (the measured maximum is below 2e-6; see tests).
pub const ATAN2_MAX_ERR: f32 = 1e-5;

/// atan2 by a degree-11 odd minimax polynomial on [0, 1] plus octant reduction.
#[inline]
pub fn fast_atan2(y: f32, x: f32) -> f32 {
    let (ax, ay) = (x.abs(), y.abs());
    let swap = ay > ax;
    let (num, den) = (ax.min(ay), ax.max(ay));
    // den = 0 only when num = 0 too: 0 / MIN_POSITIVE = 0, no branch
    let t = num / den.max(f32::MIN_POSITIVE);
    let t2 = t * t;
    let p = t
        * (0.999_977_26
            + t2 * (-0.332_623_47
                + t2 * (0.193_543_46
                    + t2 * (-0.116_432_87 + t2 * (0.052_653_32 + t2 * -0.011_721_2)))));
    let r = if swap {
        std::f32::consts::FRAC_PI_2 - p
    } else {
        p
    };
    let r = if x < 0.0 { std::f32::consts::PI - r } else { r };
    f32::copysign(r, y)
}

/// floor without a libm call (baseline x86-64 has no SSE4.1 `roundss`); exact for every f32.
#[inline]
pub fn floor_f32(v: f32) -> f32 {
    if v.abs() < 8_388_608.0 {
        let t = v as i32 as f32;
        if t > v {
            t - 1.0
        } else {
            t
        }
    } else {
        v // already an integer, or NaN
    }
}

/// floor(v) as i32 for |v| < 2^22, by float arithmetic only (rounding with the 1.5·2^23 magic
/// number, whose bits then hold the integer), so that it vectorises where a saturating `as i32`
/// does not. Larger values are clamped to ±2^22 first; NaN gives −2^22.
#[inline(always)]
#[allow(clippy::manual_clamp)] // max/min, unlike clamp, turn NaN into a number
pub fn floor_i32(v: f32) -> i32 {
    const MAGIC: f32 = 12_582_912.0; // 1.5 · 2^23
    let v = v.max(-4_194_304.0).min(4_194_304.0);
    let r = ((v + MAGIC).to_bits() as i32).wrapping_sub(MAGIC.to_bits() as i32);
    r - ((r as f32) > v) as i32
}

/// floor(q) as i32 for 0 <= q < 2^31 (NaN gives 0), vectorisable like [`floor_i32`].
#[inline(always)]
#[allow(clippy::manual_clamp)] // max/min, unlike clamp, turn NaN into a number
pub fn floor_nonneg_f64(q: f64) -> i32 {
    const MAGIC: f64 = 6_755_399_441_055_744.0; // 1.5 · 2^52
    let q = q.max(0.0).min(2_147_483_647.0);
    let r = (q + MAGIC).to_bits() as i32;
    r - ((r as f64) > q) as i32
}

/// The floor of an estimate `v`, and whether `v` lies within `margin` of an integer (or is NaN):
/// then the floor of the exact value may differ and must be evaluated.
#[inline(always)]
pub fn floor_near(v: f32, margin: f32) -> (i32, bool) {
    let f = floor_i32(v);
    let ff = f as f32;
    (f, !(v - ff > margin && ff + 1.0 - v > margin))
}

/// Whether any of `values` has a bit of `mask` set, by one branch-free pass (it vectorises): the
/// blocks of the point loops rarely flag a point, and skip their exact fix-up when none is.
#[inline(always)]
pub fn any_flagged<T>(values: &[T], mask: T) -> bool
where
    T: Copy + Default + PartialEq + std::ops::BitOr<Output = T> + std::ops::BitAnd<Output = T>,
{
    values.iter().fold(T::default(), |any, &v| any | v) & mask != T::default()
}

/// Runs `f` compiled for AVX2 + FMA when the CPU has them, else as built (baseline x86-64: SSE2).
/// `f` and what it calls must be `#[inline(always)]`/`#[inline]` to be compiled for the wider
/// vectors. No result changes: Rust never contracts `a * b + c` into an FMA on its own, so every
/// operation rounds as in the baseline build.
#[inline(always)]
pub fn vectorised<R>(f: impl FnOnce() -> R) -> R {
    #[cfg(target_arch = "x86_64")]
    {
        #[target_feature(enable = "avx2,fma")]
        fn avx2<R>(f: impl FnOnce() -> R) -> R {
            f()
        }
        let wide = std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma");
        if wide && !BASELINE.get() {
            // SAFETY: the CPU has the features `avx2` is compiled for
            return unsafe { avx2(f) };
        }
    }
    f()
}

/// Whether [`vectorised`] runs the AVX2 + FMA build on this thread (code with explicit AVX2
/// paths asks, so that the baseline comparisons of the tests cover those too).
#[inline]
pub fn wide() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::is_x86_feature_detected!("avx2")
            && std::is_x86_feature_detected!("fma")
            && !BASELINE.get()
    }
    #[cfg(not(target_arch = "x86_64"))]
    false
}

thread_local! {
    #[cfg_attr(not(target_arch = "x86_64"), allow(dead_code))]
    static BASELINE: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
}

/// Runs `f` with [`vectorised`] kept to the baseline build on this thread (tests compare both).
#[doc(hidden)]
pub fn with_baseline<R>(f: impl FnOnce() -> R) -> R {
    BASELINE.set(true);
    let r = f();
    BASELINE.set(false);
    r
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn fast_atan2_error_is_bounded() {
        let mut max = 0f64;
        let mut rng = crate::core::rng::Rng::new(1);
        for k in 0..400_000 {
            let (y, x) = if k < 1000 {
                let a = k as f64 / 1000.0 * std::f64::consts::TAU;
                (a.sin() as f32, a.cos() as f32)
            } else {
                (
                    rng.range(-100.0, 100.0) as f32,
                    rng.range(-100.0, 100.0) as f32,
                )
            };
            let e = (fast_atan2(y, x) as f64 - (y as f64).atan2(x as f64)).abs();
            max = max.max(e);
        }
        assert!(max < 2e-6, "max error {max}");
        assert!((max as f32) < ATAN2_MAX_ERR / 4.0);
        assert_eq!(fast_atan2(-0.0, -10.0), -std::f32::consts::PI);
        assert_eq!(fast_atan2(0.0, -10.0), std::f32::consts::PI);
        assert_eq!(fast_atan2(0.0, 0.0), 0.0);
    }
    #[test]
    fn floors_match_std() {
        let mut rng = crate::core::rng::Rng::new(2);
        for k in 0..100_000 {
            let v = match k % 4 {
                0 => rng.range(-5.0, 5.0),
                1 => rng.range(-3000.0, 3000.0),
                2 => (k as f64 / 10.0).round() - 5000.0,
                _ => rng.range(-1e20, 1e20),
            };
            assert_eq!(floor_f32(v as f32), (v as f32).floor(), "{v}");
        }
        for v in [
            -0.0f32, 0.0, -1.0, 1.0, -0.5, 8388607.5, -8388607.5, 1e30, -1e30,
        ] {
            assert_eq!(floor_f32(v), v.floor());
        }
        for k in 0..200_000 {
            let v = match k % 3 {
                0 => rng.range(-3000.0, 3000.0) as f32,
                1 => (k as f32 / 8.0) - 10_000.0,
                _ => rng.range(-4e6, 4e6) as f32,
            };
            assert_eq!(floor_i32(v), v.floor() as i32, "{v}");
            let q = rng.range(0.0, 1000.0) * (k % 7) as f64;
            let q = if k % 5 == 0 { q.round() } else { q };
            assert_eq!(floor_nonneg_f64(q), q.floor() as i32, "{q}");
        }
        assert_eq!(floor_i32(f32::NAN), -4_194_304);
        assert_eq!(floor_i32(1e30), 4_194_304);
        assert_eq!(floor_nonneg_f64(f64::NAN), 0);
        assert_eq!(floor_nonneg_f64(-1.0), 0);
    }
}
