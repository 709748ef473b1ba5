//! `sensor_msgs/PointCloud2` in its two wire encodings: ROS 2 CDR (with its 4-byte encapsulation
//! header and alignment) and ROS 1 serialisation (packed little-endian). Any field layout,
//! every PointField datatype, point_step/row_step, organised clouds and big-endian data decode;
//! non-finite points are skipped and counted. Encoders exist for tests and recording writers.
//! A decoded scan is bounded by its message (x, y, z may not overlap, so a point takes at least
//! 3 bytes of data) and by the record budget ([`crate::formats::mcap::DEFAULT_MAX_RECORD_BYTES`]).

use crate::scan::Scan;

/// PointField datatypes (sensor_msgs/PointField constants).
pub const INT8: u8 = 1;
pub const UINT8: u8 = 2;
pub const INT16: u8 = 3;
pub const UINT16: u8 = 4;
pub const INT32: u8 = 5;
pub const UINT32: u8 = 6;
pub const FLOAT32: u8 = 7;
pub const FLOAT64: u8 = 8;

#[derive(Clone, Debug, PartialEq)]
pub struct PointField {
    pub name: String,
    pub offset: u32,
    pub datatype: u8,
    pub count: u32,
}

/// A decoded PointCloud2 message (data borrowed or owned).
#[derive(Clone, Debug, PartialEq)]
pub struct PointCloud2 {
    pub stamp_sec: i64,
    pub stamp_nsec: u32,
    pub frame_id: String,
    pub height: u32,
    pub width: u32,
    pub fields: Vec<PointField>,
    pub is_bigendian: bool,
    pub point_step: u32,
    pub row_step: u32,
    pub data: Vec<u8>,
    pub is_dense: bool,
}

/// Which wire encoding a message uses (the MCAP channel's `message_encoding`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Encoding {
    Cdr,
    Ros1,
    /// `foxglove.PointCloud` in protobuf (see [`crate::formats::foxglove`])
    FoxgloveProtobuf,
}

fn size_of(datatype: u8) -> Option<usize> {
    match datatype {
        INT8 | UINT8 => Some(1),
        INT16 | UINT16 => Some(2),
        INT32 | UINT32 | FLOAT32 => Some(4),
        FLOAT64 => Some(8),
        _ => None,
    }
}

struct Cursor<'a> {
    buf: &'a [u8],
    pos: usize,
    origin: usize,
    big: bool,
    aligned: bool,
}

impl<'a> Cursor<'a> {
    fn take(&mut self, n: usize) -> Result<&'a [u8], String> {
        let end = self.pos.checked_add(n).filter(|&e| e <= self.buf.len());
        match end {
            Some(end) => {
                let s = &self.buf[self.pos..end];
                self.pos = end;
                Ok(s)
            }
            None => Err(format!(
                "message ends early (needs {n} bytes at offset {}, has {})",
                self.pos,
                self.buf.len()
            )),
        }
    }
    fn align(&mut self, n: usize) {
        if self.aligned {
            let off = self.pos - self.origin;
            self.pos += (n - off % n) % n;
        }
    }
    fn u8(&mut self) -> Result<u8, String> {
        Ok(self.take(1)?[0])
    }
    fn u32(&mut self) -> Result<u32, String> {
        self.align(4);
        let b: [u8; 4] = self.take(4)?.try_into().map_err(|_| "short")?;
        Ok(if self.big {
            u32::from_be_bytes(b)
        } else {
            u32::from_le_bytes(b)
        })
    }
    fn string(&mut self) -> Result<String, String> {
        let len = self.u32()? as usize;
        let bytes = self.take(len)?;
        let bytes = if self.aligned {
            bytes.strip_suffix(&[0]).unwrap_or(bytes)
        } else {
            bytes
        };
        String::from_utf8(bytes.to_vec()).map_err(|_| "a string field is not UTF-8".to_string())
    }
}

impl PointCloud2 {
    /// Decodes a message payload.
    pub fn decode(bytes: &[u8], encoding: Encoding) -> Result<PointCloud2, String> {
        if encoding == Encoding::FoxgloveProtobuf {
            return crate::formats::foxglove::decode(bytes);
        }
        let mut c = match encoding {
            Encoding::Cdr => {
                if bytes.len() < 4 {
                    return Err("message shorter than its CDR encapsulation header".into());
                }
                let big = match (bytes[0], bytes[1]) {
                    (0, 0) => true,
                    (0, 1) => false,
                    (a, b) => return Err(format!("unsupported CDR encapsulation {a:#04x}{b:02x}")),
                };
                Cursor {
                    buf: bytes,
                    pos: 4,
                    origin: 4,
                    big,
                    aligned: true,
                }
            }
            _ => Cursor {
                buf: bytes,
                pos: 0,
                origin: 0,
                big: false,
                aligned: false,
            },
        };
        let (stamp_sec, stamp_nsec) = match encoding {
            Encoding::Cdr => (c.u32()? as i32 as i64, c.u32()?),
            _ => {
                let _seq = c.u32()?;
                (c.u32()? as i64, c.u32()?)
            }
        };
        let frame_id = c.string()?;
        let height = c.u32()?;
        let width = c.u32()?;
        let nfields = c.u32()? as usize;
        if nfields > 1024 {
            return Err(format!("implausible field count {nfields}"));
        }
        let mut fields = Vec::with_capacity(nfields);
        for _ in 0..nfields {
            let name = c.string()?;
            let offset = c.u32()?;
            let datatype = c.u8()?;
            let count = c.u32()?;
            fields.push(PointField {
                name,
                offset,
                datatype,
                count,
            });
        }
        let is_bigendian = c.u8()? != 0;
        let point_step = c.u32()?;
        let row_step = c.u32()?;
        let len = c.u32()? as usize;
        let data = c.take(len)?.to_vec();
        let is_dense = c.u8().unwrap_or(1) != 0;
        Ok(PointCloud2 {
            stamp_sec,
            stamp_nsec,
            frame_id,
            height,
            width,
            fields,
            is_bigendian,
            point_step,
            row_step,
            data,
            is_dense,
        })
    }

    /// Encodes the message in `encoding` (little-endian CDR for ROS 2).
    pub fn encode(&self, encoding: Encoding) -> Vec<u8> {
        if encoding == Encoding::FoxgloveProtobuf {
            return crate::formats::foxglove::encode(self);
        }
        let mut out = Vec::new();
        let origin = if encoding == Encoding::Cdr {
            out.extend_from_slice(&[0, 1, 0, 0]);
            4
        } else {
            0
        };
        let aligned = encoding == Encoding::Cdr;
        let align = |out: &mut Vec<u8>, n: usize| {
            if aligned {
                while (out.len() - origin) % n != 0 {
                    out.push(0);
                }
            }
        };
        let u32w = |out: &mut Vec<u8>, v: u32| {
            align(out, 4);
            out.extend_from_slice(&v.to_le_bytes());
        };
        let strw = |out: &mut Vec<u8>, s: &str| {
            if aligned {
                u32w(out, s.len() as u32 + 1);
                out.extend_from_slice(s.as_bytes());
                out.push(0);
            } else {
                u32w(out, s.len() as u32);
                out.extend_from_slice(s.as_bytes());
            }
        };
        if encoding == Encoding::Ros1 {
            u32w(&mut out, 0);
        }
        u32w(&mut out, self.stamp_sec as u32);
        u32w(&mut out, self.stamp_nsec);
        strw(&mut out, &self.frame_id);
        u32w(&mut out, self.height);
        u32w(&mut out, self.width);
        u32w(&mut out, self.fields.len() as u32);
        for f in &self.fields {
            strw(&mut out, &f.name);
            u32w(&mut out, f.offset);
            out.push(f.datatype);
            u32w(&mut out, f.count);
        }
        out.push(self.is_bigendian as u8);
        u32w(&mut out, self.point_step);
        u32w(&mut out, self.row_step);
        u32w(&mut out, self.data.len() as u32);
        out.extend_from_slice(&self.data);
        out.push(self.is_dense as u8);
        out
    }

    fn field(&self, names: &[&str]) -> Result<Option<(usize, u8)>, String> {
        let Some(f) = self
            .fields
            .iter()
            .find(|f| names.contains(&f.name.as_str()))
        else {
            return Ok(None);
        };
        let size = size_of(f.datatype)
            .ok_or_else(|| format!("field {} has unknown datatype {}", f.name, f.datatype))?;
        if f.offset as usize + size > self.point_step as usize {
            return Err(format!(
                "field {} (offset {}, {size} bytes) does not fit in point_step {}",
                f.name, f.offset, self.point_step
            ));
        }
        Ok(Some((f.offset as usize, f.datatype)))
    }

    /// Converts to a scan: x, y, z required; intensity, ring and time used when present. Points with a
    /// non-finite coordinate are skipped; the second value counts them. The decoded scan may take
    /// at most [`crate::formats::mcap::DEFAULT_MAX_RECORD_BYTES`].
    pub fn to_scan(&self) -> Result<(Scan, usize), String> {
        self.to_scan_within(crate::formats::mcap::DEFAULT_MAX_RECORD_BYTES)
    }

    /// [`Self::to_scan`] where the decoded scan (points × its bytes per point: 16 for x, y, z and
    /// intensity, 2 for a ring, 4 for a time) may take at most `max_bytes`.
    pub fn to_scan_within(&self, max_bytes: u64) -> Result<(Scan, usize), String> {
        let need = |names: &[&str], what: &str| {
            self.field(names)?
                .ok_or_else(|| format!("no `{what}` field (fields: {})", self.field_names()))
        };
        let fx = need(&["x"], "x")?;
        let fy = need(&["y"], "y")?;
        let fz = need(&["z"], "z")?;
        let fi = self.field(&["intensity", "i", "remission", "reflectivity"])?;
        let fr = self.field(&["ring", "laser_id", "channel"])?;
        let ft = self.field(&["t", "time", "timestamp", "time_offset"])?;
        for (a, b, na, nb) in [(fx, fy, "x", "y"), (fx, fz, "x", "z"), (fy, fz, "y", "z")] {
            let (ea, eb) = (a.0 + width_of(a.1), b.0 + width_of(b.1));
            if a.0 < eb && b.0 < ea {
                return Err(format!(
                    "fields {na} (offset {}) and {nb} (offset {}) overlap",
                    a.0, b.0
                ));
            }
        }
        let (h, w, ps, rs) = (
            self.height as usize,
            self.width as usize,
            self.point_step as usize,
            self.row_step as usize,
        );
        let row_bytes = w.checked_mul(ps).ok_or("width × point_step overflows")?;
        if h > 0 && w > 0 {
            if rs < row_bytes {
                return Err(format!(
                    "row_step {rs} is less than width {w} × point_step {ps}"
                ));
            }
            let need_bytes = (h - 1)
                .checked_mul(rs)
                .and_then(|v| v.checked_add(row_bytes))
                .ok_or("size overflows")?;
            if self.data.len() < need_bytes {
                return Err(format!(
                    "data holds {} bytes but {h}×{w} points with row_step {rs} need {need_bytes}",
                    self.data.len()
                ));
            }
        }
        let big = self.is_bigendian;
        let n = h * w;
        let per_point = 16 + if fr.is_some() { 2 } else { 0 } + if ft.is_some() { 4 } else { 0 };
        let decoded = (n as u64).saturating_mul(per_point);
        if decoded > max_bytes {
            return Err(format!(
                "{n} points would decode to {decoded} bytes, over the --max-record-bytes budget of {max_bytes}"
            ));
        }
        let mut scan = Scan::with_capacity(n);
        let mut ring = fr.map(|_| Vec::with_capacity(n));
        let mut time = ft.map(|_| Vec::with_capacity(n));
        let mut skipped = 0;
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
                scan.intensity
                    .push(fi.map_or(0.0, |f| read(p, f, big) as f32));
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
        Ok((scan, skipped))
    }

    fn field_names(&self) -> String {
        self.fields
            .iter()
            .map(|f| f.name.as_str())
            .collect::<Vec<_>>()
            .join(", ")
    }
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
        data: crate::formats::kitti::encode_bin(scan),
        is_dense: true,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn cdr_and_ros1_round_trip() {
        let scan = Scan {
            x: vec![1.0, 2.0],
            y: vec![3.0, 4.0],
            z: vec![5.0, 6.0],
            intensity: vec![0.5, 0.25],
            ..Default::default()
        };
        let msg = from_scan_xyzi(&scan, "velo", 7);
        for enc in [Encoding::Cdr, Encoding::Ros1] {
            let back = PointCloud2::decode(&msg.encode(enc), enc).unwrap();
            assert_eq!(back, msg);
            assert_eq!(back.to_scan().unwrap(), (scan.clone(), 0));
        }
    }
    #[test]
    fn truncated_messages_are_errors() {
        let scan = Scan {
            x: vec![1.0],
            y: vec![3.0],
            z: vec![5.0],
            intensity: vec![0.5],
            ..Default::default()
        };
        let bytes = from_scan_xyzi(&scan, "velo", 7).encode(Encoding::Cdr);
        for cut in 0..bytes.len() - 1 {
            let r = PointCloud2::decode(&bytes[..cut], Encoding::Cdr).and_then(|m| m.to_scan());
            assert!(r.is_err(), "cut at {cut} decoded");
        }
    }
}
