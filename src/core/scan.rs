//! The columnar scan: what every reader produces and every stage consumes.
//! Coordinates and intensity are f32 as stored by the sensors' formats; labels are kept as stored
//! (KITTI: semantic id in the low 16 bits, instance id in the high 16; nuScenes: the fine class id).

/// One LiDAR sweep, column by column.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Scan {
    /// x of every point, metres (forward)
    pub x: Vec<f32>,
    /// y of every point, metres (left)
    pub y: Vec<f32>,
    /// z of every point, metres (up)
    pub z: Vec<f32>,
    /// KITTI remission (0..1) or nuScenes intensity (0..255), as stored.
    pub intensity: Vec<f32>,
    /// Laser index, 0 = lowest beam (nuScenes, PointCloud2 `ring`).
    pub ring: Option<Vec<u16>>,
    /// Per-point time offset in seconds (PointCloud2 `t`/`time`).
    pub time: Option<Vec<f32>>,
    /// Raw labels as stored: `semantic | instance << 16`.
    pub labels: Option<Vec<u32>>,
}

/// The semantic id of a raw stored label (low 16 bits).
#[inline]
pub fn semantic(raw: u32) -> u32 {
    raw & 0xFFFF
}

/// The instance id of a raw stored label (high 16 bits).
#[inline]
pub fn instance(raw: u32) -> u32 {
    raw >> 16
}

impl Scan {
    /// A scan of the points `x`, `y`, `z` and their `intensity`, which must be as many each.
    pub fn new(
        x: Vec<f32>,
        y: Vec<f32>,
        z: Vec<f32>,
        intensity: Vec<f32>,
    ) -> Result<Scan, crate::core::error::Error> {
        let scan = Scan {
            x,
            y,
            z,
            intensity,
            ..Default::default()
        };
        scan.check()?;
        Ok(scan)
    }
    /// Whether every column has one value per point (the optional ones when present): the
    /// readers make scans that pass; a scan built field by field should be checked before use.
    pub fn check(&self) -> Result<(), crate::core::error::Error> {
        let n = self.x.len();
        let lens = [
            ("y", Some(self.y.len())),
            ("z", Some(self.z.len())),
            ("intensity", Some(self.intensity.len())),
            ("ring", self.ring.as_ref().map(Vec::len)),
            ("time", self.time.as_ref().map(Vec::len)),
            ("labels", self.labels.as_ref().map(Vec::len)),
        ];
        for (column, len) in lens {
            if let Some(len) = len.filter(|&l| l != n) {
                return Err(crate::core::error::Error::Mismatch {
                    what: "a scan's columns",
                    left: format!("{n} x values"),
                    right: format!("{len} {column} values"),
                });
            }
        }
        Ok(())
    }
    /// The number of points.
    pub fn len(&self) -> usize {
        self.x.len()
    }
    /// Whether the scan has no point.
    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }
    /// An empty scan with room for `n` points in its four columns.
    pub fn with_capacity(n: usize) -> Self {
        Scan {
            x: Vec::with_capacity(n),
            y: Vec::with_capacity(n),
            z: Vec::with_capacity(n),
            intensity: Vec::with_capacity(n),
            ..Default::default()
        }
    }
    /// Index of the first point with a non-finite coordinate or intensity, and which of the two
    /// it is (`"coordinate"` or `"intensity"`).
    pub fn first_non_finite(&self) -> Option<(usize, &'static str)> {
        (0..self.len()).find_map(|i| {
            if !(self.x[i].is_finite() && self.y[i].is_finite() && self.z[i].is_finite()) {
                Some((i, "coordinate"))
            } else if !self.intensity[i].is_finite() {
                Some((i, "intensity"))
            } else {
                None
            }
        })
    }
    /// Keeps only the points for which `keep` is true, in order, in every column.
    pub fn retain(&mut self, keep: &[bool]) {
        fn filter<T: Copy>(v: &mut Vec<T>, keep: &[bool]) {
            let mut k = keep.iter();
            v.retain(|_| *k.next().unwrap_or(&false));
        }
        filter(&mut self.x, keep);
        filter(&mut self.y, keep);
        filter(&mut self.z, keep);
        filter(&mut self.intensity, keep);
        if let Some(r) = &mut self.ring {
            filter(r, keep);
        }
        if let Some(t) = &mut self.time {
            filter(t, keep);
        }
        if let Some(l) = &mut self.labels {
            filter(l, keep);
        }
    }
    /// Drops the points with a non-finite value; returns how many were dropped.
    pub fn drop_non_finite(&mut self) -> usize {
        self.drop_tracked(Self::finite_mask, &mut None)
    }
    /// Drops the returns at the origin (x = y = z = 0: the no-return pixels of Ouster's organised
    /// clouds, which have no direction to project); returns how many were dropped.
    pub fn drop_origin(&mut self) -> usize {
        self.drop_tracked(Self::off_origin_mask, &mut None)
    }
    /// Whether each point's coordinates and intensity are finite.
    pub fn finite_mask(&self) -> Vec<bool> {
        (0..self.len())
            .map(|i| {
                self.x[i].is_finite()
                    && self.y[i].is_finite()
                    && self.z[i].is_finite()
                    && self.intensity[i].is_finite()
            })
            .collect()
    }
    /// Whether each point is off the origin (not x = y = z = 0).
    pub fn off_origin_mask(&self) -> Vec<bool> {
        (0..self.len())
            .map(|i| self.x[i] != 0.0 || self.y[i] != 0.0 || self.z[i] != 0.0)
            .collect()
    }
    /// Keeps the points `mask` keeps; returns how many were dropped. Where some are, `kept`
    /// becomes the index, in the points before any drop, of each point kept (None: all were
    /// kept so far), so that a per-point output can be laid back over the original points.
    pub fn drop_tracked(
        &mut self,
        mask: impl Fn(&Scan) -> Vec<bool>,
        kept: &mut Option<Vec<u32>>,
    ) -> usize {
        let keep = mask(self);
        let dropped = keep.iter().filter(|k| !**k).count();
        if dropped > 0 {
            let before = kept
                .take()
                .unwrap_or_else(|| (0..self.len() as u32).collect());
            *kept = Some(
                before
                    .into_iter()
                    .zip(&keep)
                    .filter_map(|(i, &k)| k.then_some(i))
                    .collect(),
            );
            self.retain(&keep);
        }
        dropped
    }
    /// Appends point `i` of `other` (all columns this scan has).
    pub fn push_from(&mut self, other: &Scan, i: usize) {
        self.x.push(other.x[i]);
        self.y.push(other.y[i]);
        self.z.push(other.z[i]);
        self.intensity.push(other.intensity[i]);
        if let Some(r) = &mut self.ring {
            r.push(other.ring.as_ref().map_or(0, |o| o[i]));
        }
        if let Some(t) = &mut self.time {
            t.push(other.time.as_ref().map_or(0.0, |o| o[i]));
        }
        if let Some(l) = &mut self.labels {
            l.push(other.labels.as_ref().map_or(0, |o| o[i]));
        }
    }
}
