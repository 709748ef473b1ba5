//! The point cloud every message format decodes into, and its field layout: `sensor_msgs/PointField`
//! datatypes, the decoded [`PointCloud2`] (ROS 2 CDR and ROS 1 messages in
//! [`crate::input::formats::pointcloud2`], `foxglove.PointCloud` in [`crate::input::formats::foxglove`]) and its
//! conversion to a [`Scan`]. Any field layout, every datatype, point_step/row_step, organised
//! clouds and big-endian data convert; non-finite points are skipped and counted.
//! A converted scan is bounded by its message (x, y, z may not overlap, so a point takes at least
//! 3 bytes of data) and by the record budget ([`crate::input::formats::DEFAULT_MAX_RECORD_BYTES`]).

use crate::core::scan::Scan;

/// PointField datatypes (sensor_msgs/PointField constants).
pub const INT8: u8 = 1;
/// `uint8`: 1 byte, unsigned.
pub const UINT8: u8 = 2;
/// `int16`: 2 bytes, signed.
pub const INT16: u8 = 3;
/// `uint16`: 2 bytes, unsigned.
pub const UINT16: u8 = 4;
/// `int32`: 4 bytes, signed.
pub const INT32: u8 = 5;
/// `uint32`: 4 bytes, unsigned.
pub const UINT32: u8 = 6;
/// `float32`: 4 bytes.
pub const FLOAT32: u8 = 7;
/// `float64`: 8 bytes.
pub const FLOAT64: u8 = 8;

/// One field of a point (sensor_msgs/PointField).
#[derive(Clone, Debug, PartialEq)]
pub struct PointField {
    /// the field's name (`x`, `intensity`, `ring`, ...)
    pub name: String,
    /// its offset in bytes from the start of a point
    pub offset: u32,
    /// its datatype, one of [`INT8`]..=[`FLOAT64`]
    pub datatype: u8,
    /// the number of elements it holds (only the first is read)
    pub count: u32,
}

/// A decoded point cloud message (a PointCloud2, or a foxglove.PointCloud in the same structure).
#[derive(Clone, Debug, PartialEq)]
pub struct PointCloud2 {
    /// the header stamp's whole seconds
    pub stamp_sec: i64,
    /// the header stamp's nanoseconds within the second
    pub stamp_nsec: u32,
    /// the coordinate frame of the points (the header's `frame_id`)
    pub frame_id: String,
    /// rows of points (1 for an unorganised cloud)
    pub height: u32,
    /// points per row
    pub width: u32,
    /// the fields of each point
    pub fields: Vec<PointField>,
    /// whether multi-byte field values are big-endian
    pub is_bigendian: bool,
    /// bytes per point
    pub point_step: u32,
    /// bytes per row (at least `width` × `point_step`)
    pub row_step: u32,
    /// the points' bytes, row by row
    pub data: Vec<u8>,
    /// whether the message declares that it holds no invalid (NaN) points
    pub is_dense: bool,
}

/// Which wire encoding a message uses (the MCAP channel's `message_encoding` and schema; see
/// [`crate::input::formats::mcap::decode_message`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Encoding {
    /// a ROS 2 `sensor_msgs/msg/PointCloud2` in CDR (`cdr`)
    Cdr,
    /// a ROS 1 `sensor_msgs/PointCloud2` in ROS 1 serialization (`ros1`)
    Ros1,
    /// `foxglove.PointCloud` in protobuf (see [`crate::input::formats::foxglove`])
    FoxgloveProtobuf,
}

pub use crate::core::error::decode::LayoutError;

/// The size in bytes of a datatype, None for an unknown one.
pub fn size_of(datatype: u8) -> Option<usize> {
    match datatype {
        INT8 | UINT8 => Some(1),
        INT16 | UINT16 => Some(2),
        INT32 | UINT32 | FLOAT32 => Some(4),
        FLOAT64 => Some(8),
        _ => None,
    }
}

impl PointCloud2 {
    fn field(&self, names: &[&str]) -> Result<Option<(usize, u8)>, LayoutError> {
        let Some(f) = self
            .fields
            .iter()
            .find(|f| names.contains(&f.name.as_str()))
        else {
            return Ok(None);
        };
        let size = size_of(f.datatype).ok_or_else(|| LayoutError::UnknownDatatype {
            field: f.name.clone(),
            datatype: f.datatype,
        })?;
        if f.offset as usize + size > self.point_step as usize {
            return Err(LayoutError::OutsidePoint {
                field: f.name.clone(),
                offset: f.offset,
                size,
                point_step: self.point_step,
            });
        }
        Ok(Some((f.offset as usize, f.datatype)))
    }

    /// Converts to a scan: x, y, z required; intensity, ring and time used when present. Points with a
    /// non-finite coordinate are skipped; the second value counts them. The decoded scan may take
    /// at most [`crate::input::formats::DEFAULT_MAX_RECORD_BYTES`].
    pub fn to_scan(&self) -> Result<(Scan, usize), LayoutError> {
        self.to_scan_within(super::DEFAULT_MAX_RECORD_BYTES)
    }

    /// [`Self::to_scan`] where the decoded scan (points × its bytes per point: 16 for x, y, z and
    /// intensity, 2 for a ring, 4 for a time) may take at most `max_bytes`.
    pub fn to_scan_within(&self, max_bytes: u64) -> Result<(Scan, usize), LayoutError> {
        self.decode_within(max_bytes).map(|d| (d.scan, d.skipped))
    }

    /// [`Self::to_scan_within`] that also finds the first point kept whose intensity is not
    /// finite, by its index in the message (skipped points counted) and the intensity field's name.
    pub fn decode_within(&self, max_bytes: u64) -> Result<Decoded, LayoutError> {
        let need = |names: &[&str], field: &'static str| {
            self.field(names)?.ok_or_else(|| LayoutError::MissingField {
                field,
                present: self.fields.iter().map(|f| f.name.clone()).collect(),
            })
        };
        let fx = need(&["x"], "x")?;
        let fy = need(&["y"], "y")?;
        let fz = need(&["z"], "z")?;
        let fi = self.field(&INTENSITY_NAMES)?;
        let fr = self.field(&["ring", "laser_id", "channel"])?;
        let ft = self.field(&["t", "time", "timestamp", "time_offset"])?;
        for (a, b, na, nb) in [(fx, fy, "x", "y"), (fx, fz, "x", "z"), (fy, fz, "y", "z")] {
            let (ea, eb) = (a.0 + width_of(a.1), b.0 + width_of(b.1));
            if a.0 < eb && b.0 < ea {
                return Err(LayoutError::Overlap {
                    a: na,
                    a_offset: a.0,
                    b: nb,
                    b_offset: b.0,
                });
            }
        }
        let (h, w, ps, rs) = (
            self.height as usize,
            self.width as usize,
            self.point_step as usize,
            self.row_step as usize,
        );
        let row_bytes = w.checked_mul(ps).ok_or(LayoutError::RowOverflow {
            width: self.width,
            point_step: self.point_step,
        })?;
        if h > 0 && w > 0 {
            if rs < row_bytes {
                return Err(LayoutError::RowStepTooSmall {
                    row_step: self.row_step,
                    width: self.width,
                    point_step: self.point_step,
                });
            }
            let need_bytes = (h - 1)
                .checked_mul(rs)
                .and_then(|v| v.checked_add(row_bytes))
                .ok_or(LayoutError::SizeOverflow {
                    height: self.height,
                    row_step: self.row_step,
                })?;
            if self.data.len() < need_bytes {
                return Err(LayoutError::DataTooShort {
                    len: self.data.len(),
                    height: self.height,
                    width: self.width,
                    row_step: self.row_step,
                    need: need_bytes,
                });
            }
        }
        let big = self.is_bigendian;
        let n = h * w;
        let per_point = 16 + if fr.is_some() { 2 } else { 0 } + if ft.is_some() { 4 } else { 0 };
        let decoded = (n as u64).saturating_mul(per_point);
        if decoded > max_bytes {
            return Err(LayoutError::OverBudget {
                points: n,
                bytes: decoded,
                budget: max_bytes,
            });
        }
        let mut scan = Scan::with_capacity(n);
        let mut ring = fr.map(|_| Vec::with_capacity(n));
        let mut time = ft.map(|_| Vec::with_capacity(n));
        let mut skipped = 0;
        let mut bad_intensity = None;
        for r in 0..h {
            for col in 0..w {
                let base = r * rs + col * ps;
                let p = &self.data[base..base + ps];
                let (x, y, z) = (
                    read(p, fx, big) as f32,
                    read(p, fy, big) as f32,
                    read(p, fz, big) as f32,
                );
                if !(x.is_finite() && y.is_finite() && z.is_finite()) {
                    skipped += 1;
                    continue;
                }
                scan.x.push(x);
                scan.y.push(y);
                scan.z.push(z);
                let intensity = fi.map_or(0.0, |f| read(p, f, big) as f32);
                if !intensity.is_finite() && bad_intensity.is_none() {
                    bad_intensity = Some(r * w + col);
                }
                scan.intensity.push(intensity);
                if let (Some(ring), Some(f)) = (&mut ring, fr) {
                    ring.push(read(p, f, big).clamp(0.0, u16::MAX as f64) as u16);
                }
                if let (Some(time), Some(f)) = (&mut time, ft) {
                    let v = read(p, f, big);
                    // integer time fields are nanoseconds (Ouster `t`), float ones seconds (Velodyne `time`)
                    time.push(if matches!(f.1, FLOAT32 | FLOAT64) {
                        v as f32
                    } else {
                        (v * 1e-9) as f32
                    });
                }
            }
        }
        scan.ring = ring;
        scan.time = time;
        let non_finite_intensity = bad_intensity.map(|point| {
            let field = self
                .fields
                .iter()
                .find(|f| INTENSITY_NAMES.contains(&f.name.as_str()))
                .map_or_else(String::new, |f| f.name.clone());
            (point, field)
        });
        Ok(Decoded {
            scan,
            skipped,
            non_finite_intensity,
        })
    }
}

/// The names a field read as the intensity may have (the first such field is read).
const INTENSITY_NAMES: [&str; 4] = ["intensity", "i", "remission", "reflectivity"];

/// A cloud converted to a scan ([`PointCloud2::decode_within`]).
#[derive(Clone, Debug, PartialEq)]
pub struct Decoded {
    /// the points kept
    pub scan: Scan,
    /// points skipped for a non-finite coordinate
    pub skipped: usize,
    /// the first point kept with a non-finite intensity: its index in the message (counting the
    /// skipped points, row by row) and the name of the intensity field
    pub non_finite_intensity: Option<(usize, String)>,
}

fn width_of(datatype: u8) -> usize {
    size_of(datatype).unwrap_or(8)
}

#[inline]
fn read(p: &[u8], (offset, datatype): (usize, u8), big: bool) -> f64 {
    macro_rules! get {
        ($t:ty, $n:expr) => {{
            let b: [u8; $n] = p[offset..offset + $n].try_into().unwrap_or([0; $n]);
            (if big {
                <$t>::from_be_bytes(b)
            } else {
                <$t>::from_le_bytes(b)
            }) as f64
        }};
    }
    match datatype {
        INT8 => p[offset] as i8 as f64,
        UINT8 => p[offset] as f64,
        INT16 => get!(i16, 2),
        UINT16 => get!(u16, 2),
        INT32 => get!(i32, 4),
        UINT32 => get!(u32, 4),
        FLOAT32 => get!(f32, 4),
        _ => get!(f64, 8),
    }
}

/// A flat little-endian cloud of x, y, z, intensity f32 (the KITTI layout), for writers and tests.
pub fn from_scan_xyzi(scan: &Scan, frame_id: &str, stamp_sec: i64) -> PointCloud2 {
    let fields = ["x", "y", "z", "intensity"]
        .iter()
        .enumerate()
        .map(|(i, n)| PointField {
            name: n.to_string(),
            offset: 4 * i as u32,
            datatype: FLOAT32,
            count: 1,
        })
        .collect();
    PointCloud2 {
        stamp_sec,
        stamp_nsec: 0,
        frame_id: frame_id.into(),
        height: 1,
        width: scan.len() as u32,
        fields,
        is_bigendian: false,
        point_step: 16,
        row_step: 16 * scan.len() as u32,
        data: super::kitti::encode_bin(scan),
        is_dense: true,
    }
}
