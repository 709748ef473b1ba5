//! `foxglove.PointCloud` (protobuf), decoded into the same [`PointCloud2`] structure so that field
//! handling is shared: timestamp (1), frame_id (2), pose (3, ignored), point_stride (4), fields (5:
//! name 1, offset 2, type 3), data (6, little-endian). A small hand-written protobuf reader; every
//! length is checked, so hostile bytes give an error, never a panic.

use super::pointcloud2::{PointCloud2, PointField};

struct Reader<'a> {
    buf: &'a [u8],
    pos: usize,
}

impl<'a> Reader<'a> {
    fn varint(&mut self) -> Result<u64, String> {
        let mut v = 0u64;
        for shift in (0..64).step_by(7) {
            let b = *self
                .buf
                .get(self.pos)
                .ok_or("protobuf varint runs past the end")?;
            self.pos += 1;
            v |= ((b & 0x7F) as u64) << shift;
            if b & 0x80 == 0 {
                return Ok(v);
            }
        }
        Err("protobuf varint longer than 10 bytes".into())
    }
    fn take(&mut self, n: usize) -> Result<&'a [u8], String> {
        let end = self
            .pos
            .checked_add(n)
            .filter(|&e| e <= self.buf.len())
            .ok_or("protobuf field runs past the end")?;
        let s = &self.buf[self.pos..end];
        self.pos = end;
        Ok(s)
    }
    /// The next (field number, value) pair.
    fn field(&mut self) -> Result<Option<(u64, Value<'a>)>, String> {
        if self.pos >= self.buf.len() {
            return Ok(None);
        }
        let key = self.varint()?;
        let v = match key & 7 {
            0 => Value::Int(self.varint()?),
            1 => Value::Int(u64::from_le_bytes(
                self.take(8)?.try_into().map_err(|_| "short")?,
            )),
            2 => {
                let n = self.varint()? as usize;
                Value::Bytes(self.take(n)?)
            }
            5 => Value::Int(
                u32::from_le_bytes(self.take(4)?.try_into().map_err(|_| "short")?) as u64,
            ),
            w => return Err(format!("unsupported protobuf wire type {w}")),
        };
        Ok(Some((key >> 3, v)))
    }
}

enum Value<'a> {
    Int(u64),
    Bytes(&'a [u8]),
}

/// foxglove NumericType → PointField datatype.
fn datatype(t: u64) -> Result<u8, String> {
    use super::pointcloud2::*;
    Ok(match t {
        1 => UINT8,
        2 => INT8,
        3 => UINT16,
        4 => INT16,
        5 => UINT32,
        6 => INT32,
        7 => FLOAT32,
        8 => FLOAT64,
        _ => return Err(format!("unknown foxglove NumericType {t}")),
    })
}

fn text(b: &[u8]) -> Result<String, String> {
    String::from_utf8(b.to_vec()).map_err(|_| "a string field is not UTF-8".to_string())
}

/// Decodes a `foxglove.PointCloud` message.
pub fn decode(bytes: &[u8]) -> Result<PointCloud2, String> {
    let mut r = Reader { buf: bytes, pos: 0 };
    let (mut sec, mut nsec, mut frame_id, mut stride, mut fields, mut data) =
        (0i64, 0u32, String::new(), 0u32, Vec::new(), Vec::new());
    while let Some((num, v)) = r.field()? {
        match (num, v) {
            (1, Value::Bytes(b)) => {
                let mut t = Reader { buf: b, pos: 0 };
                while let Some((n, v)) = t.field()? {
                    match (n, v) {
                        (1, Value::Int(s)) => sec = s as i64,
                        (2, Value::Int(ns)) => nsec = ns as u32,
                        _ => {}
                    }
                }
            }
            (2, Value::Bytes(b)) => frame_id = text(b)?,
            (4, Value::Int(s)) => {
                stride = u32::try_from(s).map_err(|_| "point_stride too large")?
            }
            (5, Value::Bytes(b)) => {
                let mut f = Reader { buf: b, pos: 0 };
                let (mut name, mut offset, mut dt) = (String::new(), 0u32, 0u8);
                while let Some((n, v)) = f.field()? {
                    match (n, v) {
                        (1, Value::Bytes(s)) => name = text(s)?,
                        (2, Value::Int(o)) => {
                            offset = u32::try_from(o).map_err(|_| "field offset too large")?
                        }
                        (3, Value::Int(t)) => dt = datatype(t)?,
                        _ => {}
                    }
                }
                fields.push(PointField {
                    name,
                    offset,
                    datatype: dt,
                    count: 1,
                });
            }
            (6, Value::Bytes(b)) => data = b.to_vec(),
            _ => {}
        }
    }
    if stride == 0 {
        return Err("point_stride is 0".into());
    }
    let width = u32::try_from(data.len() / stride as usize)
        .map_err(|_| "too many points for one message")?;
    let row_step = stride
        .checked_mul(width)
        .ok_or("point_stride × points overflows")?;
    Ok(PointCloud2 {
        stamp_sec: sec,
        stamp_nsec: nsec,
        frame_id,
        height: 1,
        width,
        fields,
        is_bigendian: false,
        point_step: stride,
        row_step,
        data,
        is_dense: false,
    })
}

/// Encodes a flat little-endian cloud as `foxglove.PointCloud` (for writers and tests).
pub fn encode(msg: &PointCloud2) -> Vec<u8> {
    fn varint(out: &mut Vec<u8>, mut v: u64) {
        while v >= 0x80 {
            out.push((v as u8) | 0x80);
            v >>= 7;
        }
        out.push(v as u8);
    }
    fn bytes(out: &mut Vec<u8>, num: u64, b: &[u8]) {
        varint(out, num << 3 | 2);
        varint(out, b.len() as u64);
        out.extend_from_slice(b);
    }
    let mut out = Vec::new();
    let mut ts = Vec::new();
    varint(&mut ts, 1 << 3);
    varint(&mut ts, msg.stamp_sec as u64);
    varint(&mut ts, 2 << 3);
    varint(&mut ts, msg.stamp_nsec as u64);
    bytes(&mut out, 1, &ts);
    bytes(&mut out, 2, msg.frame_id.as_bytes());
    varint(&mut out, 4 << 3 | 5);
    out.extend_from_slice(&msg.point_step.to_le_bytes());
    for f in &msg.fields {
        let mut e = Vec::new();
        bytes(&mut e, 1, f.name.as_bytes());
        varint(&mut e, 2 << 3 | 5);
        e.extend_from_slice(&f.offset.to_le_bytes());
        let t = match f.datatype {
            2 => 1,
            1 => 2,
            4 => 3,
            3 => 4,
            6 => 5,
            5 => 6,
            7 => 7,
            _ => 8,
        };
        varint(&mut e, 3 << 3);
        varint(&mut e, t);
        bytes(&mut out, 5, &e);
    }
    bytes(&mut out, 6, &msg.data);
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn round_trip_and_truncation() {
        let scan = crate::scan::Scan {
            x: vec![1.0, 2.0],
            y: vec![3.0, 4.0],
            z: vec![5.0, 6.0],
            intensity: vec![0.5, 0.25],
            ..Default::default()
        };
        let mut msg = crate::formats::pointcloud2::from_scan_xyzi(&scan, "lidar", 3);
        msg.is_dense = false;
        let bytes = encode(&msg);
        let back = decode(&bytes).unwrap();
        assert_eq!(back, msg);
        assert_eq!(back.to_scan().unwrap().0, scan);
        for cut in 0..bytes.len() - 1 {
            let _ = decode(&bytes[..cut]).and_then(|m| m.to_scan());
        }
    }
}
