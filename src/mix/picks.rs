//! Which input point each output point is: a compact provenance list (bit 31 set = from B),
//! turned into a scan by one gather over every column.

use crate::scan::Scan;

const FROM_B: u32 = 1 << 31;

/// The provenance of an output scan.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Picks(pub Vec<u32>);

impl Picks {
    pub fn with_capacity(n: usize) -> Self {
        Picks(Vec::with_capacity(n))
    }
    pub fn extend_a(&mut self, idx: &[u32]) {
        self.0.extend_from_slice(idx);
    }
    pub fn extend_b(&mut self, idx: &[u32]) {
        self.0.extend(idx.iter().map(|i| i | FROM_B));
    }
    pub fn push_a(&mut self, i: usize) {
        self.0.push(i as u32);
    }
    pub fn push_b(&mut self, i: usize) {
        self.0.push(i as u32 | FROM_B);
    }
    pub fn len(&self) -> usize {
        self.0.len()
    }
    pub fn is_empty(&self) -> bool {
        self.0.is_empty()
    }
    /// (from A, from B) counts.
    pub fn counts(&self) -> (usize, usize) {
        let b = self.0.iter().filter(|&&p| p & FROM_B != 0).count();
        (self.0.len() - b, b)
    }
    /// Decoded: (from_b, index).
    pub fn iter(&self) -> impl Iterator<Item = (bool, usize)> + '_ {
        self.0
            .iter()
            .map(|&p| (p & FROM_B != 0, (p & !FROM_B) as usize))
    }
    /// Materialises the output: every column of A and B, in pick order.
    pub fn gather(&self, a: &Scan, b: &Scan) -> Scan {
        fn col<T: Copy>(picks: &[u32], a: &[T], b: &[T]) -> Vec<T> {
            picks
                .iter()
                .map(|&p| {
                    if p & FROM_B == 0 {
                        a[p as usize]
                    } else {
                        b[(p & !FROM_B) as usize]
                    }
                })
                .collect()
        }
        fn opt<T: Copy + Default>(
            picks: &[u32],
            a: &Option<Vec<T>>,
            b: &Option<Vec<T>>,
            na: usize,
            nb: usize,
        ) -> Option<Vec<T>> {
            if a.is_none() && b.is_none() {
                return None;
            }
            let fill = |v: &Option<Vec<T>>, n| v.clone().unwrap_or_else(|| vec![T::default(); n]);
            Some(col(picks, &fill(a, na), &fill(b, nb)))
        }
        let p = &self.0;
        Scan {
            x: col(p, &a.x, &b.x),
            y: col(p, &a.y, &b.y),
            z: col(p, &a.z, &b.z),
            intensity: col(p, &a.intensity, &b.intensity),
            ring: opt(p, &a.ring, &b.ring, a.len(), b.len()),
            time: opt(p, &a.time, &b.time, a.len(), b.len()),
            labels: opt(p, &a.labels, &b.labels, a.len(), b.len()),
        }
    }
}
