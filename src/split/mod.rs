//! `split`: which scans are labeled. The uniform track draws one seeded permutation of the subset
//! and labels its first floor(N·p/100) scans for every ratio p, so splits nest. The sequential
//! track labels, in each sequence or scene, K contiguous blocks grown from seeded anchors, with
//! per-sequence counts proportional to the sequence and monotone in p, so they nest too.

pub mod files;
pub mod import;
pub mod pickle;

use crate::core::error::{Error, Result};
use crate::core::rng::{Rng, Stream};
use crate::input::dataset::{Dataset, ScanRef};
use std::collections::BTreeMap;

impl Ord for Ratio {
    fn cmp(&self, other: &Self) -> std::cmp::Ordering {
        self.micro().cmp(&other.micro())
    }
}
impl PartialOrd for Ratio {
    fn partial_cmp(&self, other: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(other))
    }
}

/// A labeled ratio in percent, kept exact as a decimal (e.g. "10", "0.5"). Ordered by value.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Ratio {
    /// numerator over 10^scale percent
    num: u64,
    scale: u32,
}

impl Ratio {
    /// The value in millionths of a percent (at most 6 decimals are accepted), for ordering.
    fn micro(&self) -> u64 {
        self.num * 10u64.pow(6 - self.scale)
    }
    /// Parses a percentage such as `10`, `0.5` or `10%`: above 0, at most 100, at most 6 decimals.
    pub fn parse(s: &str) -> Result<Ratio> {
        let bad = || Error::BadRatio {
            value: s.to_string(),
        };
        let s = s.trim().trim_end_matches('%');
        let (int, frac) = s.split_once('.').unwrap_or((s, ""));
        let frac = frac.trim_end_matches('0');
        let digits = format!("{int}{frac}");
        let num: u64 = digits.parse().map_err(|_| bad())?;
        let r = Ratio {
            num,
            scale: frac.len() as u32,
        };
        if num == 0 || frac.len() > 6 || num > 100 * 10u64.pow(r.scale) {
            return Err(bad());
        }
        Ok(r)
    }
    /// floor(n · p / 100), exactly.
    pub fn count(&self, n: usize) -> usize {
        ((n as u128 * self.num as u128) / (100 * 10u128.pow(self.scale))) as usize
    }
    /// As written in file names: `10`, `0.5`.
    pub fn label(&self) -> String {
        let d = 10u64.pow(self.scale);
        if self.scale == 0 {
            format!("{}", self.num)
        } else {
            format!(
                "{}.{:0w$}",
                self.num / d,
                self.num % d,
                w = self.scale as usize
            )
        }
    }
}

impl std::str::FromStr for Ratio {
    type Err = Error;
    fn from_str(s: &str) -> Result<Ratio> {
        Ratio::parse(s)
    }
}

/// Whether a scan of `subset` is in the scans a split of `chosen` covers: those of the subset
/// chosen, or for `all` (None) every scan but the test subset's, whose scans have no labels
/// (SemanticKITTI sequences 11–21, the nuScenes test scenes) and so can be no split's labeled
/// scans. One rule for making, checking and completing splits.
pub fn covers(
    chosen: Option<crate::input::subsets::Subset>,
    subset: crate::input::subsets::Subset,
) -> bool {
    match chosen {
        Some(c) => subset == c,
        None => subset != crate::input::subsets::Subset::Test,
    }
}

/// The subset a split covers when none is named: the training set, or every scan (None) where
/// no scan is in a standard subset (recordings, single files, unknown sequences or scenes), which
/// have no training set. One default for making, checking and completing splits.
pub fn default_subset(
    ds: &crate::input::dataset::Dataset,
) -> Option<crate::input::subsets::Subset> {
    ds.has_standard_subsets()
        .then_some(crate::input::subsets::Subset::Train)
}

/// How a split picks its labeled scans.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Track {
    /// the first floor(N·p/100) scans of one seeded permutation of the subset
    Uniform,
    /// contiguous blocks grown from seeded anchors in each sequence or scene
    Sequential,
}

/// One ratio's split, as indices into the dataset's scans, in dataset order.
#[derive(Clone, Debug)]
pub struct Split {
    /// the share of the subset labeled, in percent
    pub ratio: Ratio,
    /// the labeled scans
    pub labeled: Vec<usize>,
    /// the subset's other scans
    pub unlabeled: Vec<usize>,
}

fn finish(ratios: &[Ratio], subset: &[usize], labeled_sets: Vec<Vec<usize>>) -> Vec<Split> {
    ratios
        .iter()
        .zip(labeled_sets)
        .map(|(r, mut labeled)| {
            labeled.sort_unstable();
            let set: std::collections::HashSet<usize> = labeled.iter().copied().collect();
            let unlabeled = subset
                .iter()
                .copied()
                .filter(|i| !set.contains(i))
                .collect();
            Split {
                ratio: r.clone(),
                labeled,
                unlabeled,
            }
        })
        .collect()
}

/// Uniform splits of `subset` (dataset indices) for every ratio, nested, from one permutation.
pub fn uniform(subset: &[usize], ratios: &[Ratio], seed: u64) -> Vec<Split> {
    let mut perm = subset.to_vec();
    perm.sort_unstable();
    Rng::new(seed).shuffle(&mut perm);
    let sets = ratios
        .iter()
        .map(|r| perm[..r.count(perm.len())].to_vec())
        .collect();
    finish(ratios, subset, sets)
}

/// The order in which a sequence of `n` frames gains labeled frames: any prefix is the union of at
/// most `k` contiguous runs, grown round-robin from `k` seeded anchors (right first, then left).
fn growth_order(n: usize, k: usize, rng: &mut Rng) -> Vec<usize> {
    let k = k.clamp(1, n.max(1));
    let mut anchors: Vec<usize> = Vec::new();
    // anchors at seeded offsets inside k equal strata, so blocks spread over the sequence
    for b in 0..k {
        let (lo, hi) = (b * n / k, ((b + 1) * n / k).max(b * n / k + 1));
        anchors.push(lo + rng.below((hi - lo) as u64) as usize);
    }
    let mut taken = vec![false; n];
    let mut order = Vec::with_capacity(n);
    let mut ends: Vec<(usize, usize)> = anchors.iter().map(|&a| (a, a)).collect(); // [lo, hi)
    while order.len() < n {
        let before = order.len();
        for e in ends.iter_mut() {
            let (lo, hi) = *e;
            if lo == hi {
                if !taken[lo] {
                    taken[lo] = true;
                    order.push(lo);
                }
                *e = (lo, lo + 1);
            } else if hi < n && !taken[hi] {
                taken[hi] = true;
                order.push(hi);
                e.1 = hi + 1;
            } else if lo > 0 && !taken[lo - 1] {
                taken[lo - 1] = true;
                order.push(lo - 1);
                e.0 = lo - 1;
            }
        }
        if order.len() == before {
            // every block is walled in: start a new run at the first free frame (only reached
            // when blocks merged, never below k runs in the labeled part)
            if let Some(f) = taken.iter().position(|t| !t) {
                ends.push((f, f));
            }
        }
    }
    order
}

/// Per-sequence labeled counts for each ratio: proportional to sequence length, summing to
/// floor(N·p/100), and monotone in p (each step distributes only the increment).
fn sequence_counts(sizes: &[usize], totals: &[usize]) -> Vec<Vec<usize>> {
    let n: usize = sizes.iter().sum();
    let mut current = vec![0usize; sizes.len()];
    let mut out = Vec::new();
    for &t in totals {
        let mut left = t.saturating_sub(current.iter().sum());
        let deficit: Vec<f64> = sizes
            .iter()
            .zip(&current)
            .map(|(&s, &c)| (t as f64 * s as f64 / n.max(1) as f64 - c as f64).max(0.0))
            .collect();
        for (i, d) in deficit.iter().enumerate() {
            let add = (d.floor() as usize).min(sizes[i] - current[i]).min(left);
            current[i] += add;
            left -= add;
        }
        let mut by_remainder: Vec<usize> = (0..sizes.len()).collect();
        by_remainder.sort_by(|&a, &b| {
            let (ra, rb) = (
                deficit[a] - deficit[a].floor(),
                deficit[b] - deficit[b].floor(),
            );
            rb.partial_cmp(&ra)
                .unwrap_or(std::cmp::Ordering::Equal)
                .then(a.cmp(&b))
        });
        while left > 0 {
            let before = left;
            for &i in &by_remainder {
                if left > 0 && current[i] < sizes[i] {
                    current[i] += 1;
                    left -= 1;
                }
            }
            if left == before {
                break;
            }
        }
        out.push(current.clone());
    }
    out
}

/// Sequential splits: per sequence (in `subset`), contiguous blocks, nested across ratios.
pub fn sequential(
    ds: &Dataset,
    subset: &[usize],
    ratios: &[Ratio],
    seed: u64,
    blocks: usize,
) -> Vec<Split> {
    let mut by_seq: BTreeMap<&str, Vec<usize>> = BTreeMap::new();
    for &i in subset {
        by_seq
            .entry(ds.scans[i].sequence.as_str())
            .or_default()
            .push(i);
    }
    for v in by_seq.values_mut() {
        v.sort_by_key(|&i| ds.scans[i].frame);
    }
    let seqs: Vec<(&str, Vec<usize>)> = by_seq.into_iter().collect();
    let sizes: Vec<usize> = seqs.iter().map(|s| s.1.len()).collect();
    let totals: Vec<usize> = ratios.iter().map(|r| r.count(subset.len())).collect();
    let mut order = ratios.iter().enumerate().collect::<Vec<_>>();
    order.sort_by(|a, b| a.1.cmp(b.1));
    let sorted_totals: Vec<usize> = order.iter().map(|(i, _)| totals[*i]).collect();
    let counts_sorted = sequence_counts(&sizes, &sorted_totals);
    let growth: Vec<Vec<usize>> = seqs
        .iter()
        .enumerate()
        .map(|(si, (_, frames))| {
            growth_order(
                frames.len(),
                blocks,
                &mut Rng::derive(seed, Stream::SplitGrowth, si as u64),
            )
        })
        .collect();
    let mut sets = vec![Vec::new(); ratios.len()];
    for (pos, (ri, _)) in order.iter().enumerate() {
        for (si, (_, frames)) in seqs.iter().enumerate() {
            let c = counts_sorted[pos][si];
            sets[*ri].extend(growth[si][..c].iter().map(|&f| frames[f]));
        }
    }
    finish(ratios, subset, sets)
}

/// Labeled counts per sequence, for reports.
pub fn per_sequence(scans: &[ScanRef], idx: &[usize]) -> BTreeMap<String, usize> {
    let mut m = BTreeMap::new();
    for &i in idx {
        *m.entry(scans[i].sequence.clone()).or_insert(0) += 1;
    }
    m
}

#[cfg(test)]
mod tests {
    #[test]
    fn ratios_order_by_value_whatever_their_decimals() {
        let r = |s: &str| Ratio::parse(s).unwrap();
        let mut v = [
            r("10"),
            r("0.5"),
            r("1"),
            r("33.333333"),
            r("0.25"),
            r("100"),
        ];
        v.sort();
        let labels: Vec<String> = v.iter().map(|x| x.label()).collect();
        assert_eq!(labels, ["0.25", "0.5", "1", "10", "33.333333", "100"]);
        assert!(r("0.5") < r("1") && r("1.5") > r("1"));
    }
    use super::*;
    #[test]
    fn ratios_count_exactly() {
        let p = |s| Ratio::parse(s).unwrap();
        assert_eq!(
            [p("1"), p("10"), p("20"), p("50")].map(|r| r.count(19130)),
            [191, 1913, 3826, 9565]
        );
        assert_eq!(p("0.5").count(1000), 5);
        assert_eq!(p("0.5").label(), "0.5");
        assert!(
            Ratio::parse("0").is_err()
                && Ratio::parse("150").is_err()
                && Ratio::parse("x").is_err()
        );
    }
    #[test]
    fn growth_prefixes_are_at_most_k_runs() {
        let mut rng = Rng::new(3);
        for (n, k) in [(100, 1), (100, 3), (7, 5), (1, 2), (50, 50)] {
            let order = growth_order(n, k, &mut rng);
            let mut sorted = order.clone();
            sorted.sort_unstable();
            assert_eq!(sorted, (0..n).collect::<Vec<_>>());
            for len in 1..=n {
                let mut pre = order[..len].to_vec();
                pre.sort_unstable();
                let runs = 1 + pre.windows(2).filter(|w| w[1] != w[0] + 1).count();
                assert!(runs <= k.min(n), "n {n} k {k} prefix {len}: {runs} runs");
            }
        }
    }
    #[test]
    fn sequence_counts_sum_and_grow() {
        let sizes = [4541, 1101, 4661, 801, 271, 2761, 1101, 1101, 1591, 1201];
        let totals = [191, 1913, 3826, 9565];
        let c = sequence_counts(&sizes, &totals);
        for (t, row) in totals.iter().zip(&c) {
            assert_eq!(row.iter().sum::<usize>(), *t);
        }
        for w in c.windows(2) {
            assert!(w[0].iter().zip(&w[1]).all(|(a, b)| a <= b));
        }
    }
}
