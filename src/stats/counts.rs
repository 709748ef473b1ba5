//! The integer tables `stats` accumulates: `counts[class][area]` (class 0 = ignore, counted in its
//! own row) and the per-class range-view heatmaps [C+1, H, W]. Being integers, tables of shards
//! add up to the table of one run exactly, in any order and with any number of threads.

/// A [classes × areas] table of point counts, row-major.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Counts {
    /// rows: the ignore class 0 and classes 1…C
    pub classes: usize,
    /// columns: the partition's areas (M; I · M for the grid)
    pub areas: usize,
    /// the counts, `classes` × `areas`, row-major: cell (c, a) at `c * areas + a`
    pub data: Vec<u64>,
}

impl Counts {
    /// A table of zeros with `classes` rows (class 0 included) and `areas` columns.
    pub fn new(classes: usize, areas: usize) -> Self {
        Counts {
            classes,
            areas,
            data: vec![0; classes * areas],
        }
    }
    /// The points of class `class` in area `area`.
    #[inline]
    pub fn get(&self, class: usize, area: usize) -> u64 {
        self.data[class * self.areas + area]
    }
    /// Adds `n` points to the cell (`class`, `area`).
    pub fn add(&mut self, class: usize, area: usize, n: u64) {
        self.data[class * self.areas + area] += n;
    }
    /// Adds one point per (area, class) pair (every class < `classes`, every area < `areas`).
    pub fn add_points(&mut self, areas: &[u16], classes: Option<&[u8]>) {
        let a = self.areas;
        match classes {
            Some(cls) => {
                // neighbouring points mostly share their (class, area): four copies of the table
                // take turns, so that an increment need not wait for the one before it
                let n = self.data.len();
                let mut part = vec![0u64; 4 * n];
                let (p01, p23) = part.split_at_mut(2 * n);
                let (p0, p1) = p01.split_at_mut(n);
                let (p2, p3) = p23.split_at_mut(n);
                let len = areas.len().min(cls.len());
                let (areas, cls) = (&areas[..len], &cls[..len]);
                let at = |k: usize| cls[k] as usize * a + areas[k] as usize;
                let quads = len / 4;
                for q in 0..quads {
                    let k = 4 * q;
                    p0[at(k)] += 1;
                    p1[at(k + 1)] += 1;
                    p2[at(k + 2)] += 1;
                    p3[at(k + 3)] += 1;
                }
                for k in 4 * quads..len {
                    p0[at(k)] += 1;
                }
                for (i, d) in self.data.iter_mut().enumerate() {
                    *d += p0[i] + p1[i] + p2[i] + p3[i];
                }
            }
            None => {
                for &ar in areas {
                    self.data[ar as usize] += 1;
                }
            }
        }
    }
    /// The points of class `class` over all areas.
    pub fn class_total(&self, class: usize) -> u64 {
        self.data[class * self.areas..(class + 1) * self.areas]
            .iter()
            .sum()
    }
    /// The points of area `area`, labeled (classes 1…C) or all.
    pub fn area_total(&self, area: usize, labeled_only: bool) -> u64 {
        let first = usize::from(labeled_only);
        (first..self.classes).map(|c| self.get(c, area)).sum()
    }
    /// The table as rows, class 0 first.
    pub fn rows(&self) -> Vec<Vec<u64>> {
        self.data
            .chunks(self.areas.max(1))
            .map(<[u64]>::to_vec)
            .collect()
    }
    /// Adds `other` (of the same shape) into `self`.
    pub fn merge(&mut self, other: &Counts) {
        debug_assert_eq!((self.classes, self.areas), (other.classes, other.areas));
        for (a, b) in self.data.iter_mut().zip(&other.data) {
            *a += b;
        }
    }
    /// [`Counts::merge`] of counts read from files: false where a sum would pass u64::MAX (then
    /// `self` is left part-added and is to be dropped).
    pub fn try_merge(&mut self, other: &Counts) -> bool {
        if (self.classes, self.areas) != (other.classes, other.areas) {
            return false;
        }
        for (a, b) in self.data.iter_mut().zip(&other.data) {
            match a.checked_add(*b) {
                Some(v) => *a = v,
                None => return false,
            }
        }
        true
    }
}

/// Adds `other` into `heat` element by element (saturating: a pixel count stops at u32::MAX).
pub fn merge_heat(heat: &mut [u32], other: &[u32]) {
    for (a, b) in heat.iter_mut().zip(other) {
        *a = a.saturating_add(*b);
    }
}
