//! numpy's float64 reductions, in numpy's own order of additions, so that a mean lasermix prints
//! is the reference's to the last digit. `np.sum` (and so `mean`, `nansum`, `nanmean`) adds a
//! contiguous array by pairwise summation (numpy/_core/src/umath/loops_utils.h.src,
//! `pairwise_sum`): fewer than 8 values one after another; up to 128 in eight interleaved
//! accumulators combined as ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7)), the rest added
//! after; longer arrays split in two at a multiple of 8 below the middle. The reduction starts
//! from the identity 0.0. `nansum` and `nanmean` replace NaN by 0 in place (positions kept), and
//! `nanmean` divides by the count of values that are not NaN. Adding the same numbers in another
//! order differs in the last bit for a third to a half of random IoU vectors.

/// `np.sum(a)` of a contiguous float64 array.
pub fn sum(a: &[f64]) -> f64 {
    0.0 + pairwise(a)
}

/// `np.mean(a)`: the sum divided by the length (NaN for none).
pub fn mean(a: &[f64]) -> f64 {
    sum(a) / a.len() as f64
}

/// `np.nansum(a)`: NaN counted as 0 where it stands.
pub fn nansum(a: &[f64]) -> f64 {
    let zeroed: Vec<f64> = a
        .iter()
        .map(|&v| if v.is_nan() { 0.0 } else { v })
        .collect();
    sum(&zeroed)
}

/// `np.nanmean(a)`: the nansum divided by the count of values that are not NaN (NaN for none).
pub fn nanmean(a: &[f64]) -> f64 {
    let kept = a.iter().filter(|v| !v.is_nan()).count();
    nansum(a) / kept as f64
}

fn pairwise(a: &[f64]) -> f64 {
    let n = a.len();
    if n < 8 {
        a.iter().fold(-0.0, |r, &v| r + v)
    } else if n <= 128 {
        let mut r = [0.0f64; 8];
        r.copy_from_slice(&a[..8]);
        let whole = n - n % 8;
        for block in a[8..whole].chunks_exact(8) {
            for (acc, &v) in r.iter_mut().zip(block) {
                *acc += v;
            }
        }
        let res = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]));
        a[whole..].iter().fold(res, |r, &v| r + v)
    } else {
        let half = n / 2;
        let half = half - half % 8;
        pairwise(&a[..half]) + pairwise(&a[half..])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The order matters and is numpy's: a vector whose sequential sum differs from its pairwise
    /// sum in the last bit. The values are those of `np.sum` on numpy 2.4 for these inputs
    /// (0.1 × 10 in eight accumulators: 0.1 + 0.1 paired, not 0.1 added ten times).
    #[test]
    fn pairwise_order_is_numpys() {
        let tenth = [0.1f64; 10];
        let sequential: f64 = tenth.iter().sum();
        assert_eq!(sequential, 0.9999999999999999);
        // np.sum(np.full(10, 0.1)) == 1.0 (numpy 2.4.6)
        assert_eq!(sum(&tenth), 1.0);
        // fewer than 8: one after another, as numpy
        assert_eq!(sum(&[0.1; 7]), [0.1f64; 7].iter().sum::<f64>());
        // NaN kept out of nanmean's count but its position stays a zero
        let v = [0.5, f64::NAN, 0.25, 0.125];
        assert_eq!(nanmean(&v), 0.875 / 3.0);
        assert!(nanmean(&[f64::NAN]).is_nan());
        assert!(mean(&[]).is_nan());
    }
}
