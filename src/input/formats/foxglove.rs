//! `foxglove.PointCloud` (protobuf), decoded into the shared [`PointCloud2`] of
//! [`crate::input::formats::fields`] so that field handling is shared: timestamp (1), frame_id (2), pose
//! (3, ignored), point_stride (4), fields (5: name 1, offset 2, type 3), data (6, little-endian).
//! A small hand-written protobuf reader; every length is checked, so hostile bytes give an error,
//! never a panic.

use super::fields::{
    PointCloud2, PointField, FLOAT32, FLOAT64, INT16, INT32, INT8, UINT16, UINT32, UINT8,
};

pub use crate::core::error::decode::FoxgloveError as DecodeError;

struct Reader<'a> {
    buf: &'a [u8],
    pos: usize,
    /// where `buf` starts in the message
    base: usize,
}

impl<'a> Reader<'a> {
    fn varint(&mut self) -> Result<u64, DecodeError> {
        let offset = self.base + self.pos;
        let mut v = 0u64;
        for shift in (0..64).step_by(7) {
            let b = *self
                .buf
                .get(self.pos)
                .ok_or(DecodeError::VarintPastEnd { offset })?;
            self.pos += 1;
            v |= ((b & 0x7F) as u64) << shift;
            if b & 0x80 == 0 {
                return Ok(v);
            }
        }
        Err(DecodeError::VarintTooLong { offset })
    }
    fn take(&mut self, n: u64) -> Result<&'a [u8], DecodeError> {
        let past_end = DecodeError::FieldPastEnd {
            needs: n,
            offset: self.base + self.pos,
            len: self.base + self.buf.len(),
        };
        let end = usize::try_from(n)
            .ok()
            .and_then(|n| self.pos.checked_add(n))
            .filter(|&e| e <= self.buf.len())
            .ok_or(past_end)?;
        let s = &self.buf[self.pos..end];
        self.pos = end;
        Ok(s)
    }
    /// A reader of the embedded message `b`, taken from this one.
    fn nested(&self, b: &'a [u8]) -> Reader<'a> {
        Reader {
            buf: b,
            pos: 0,
            base: self.base + self.pos - b.len(),
        }
    }
    /// The next (field number, value) pair.
    fn field(&mut self) -> Result<Option<(u64, Value<'a>)>, DecodeError> {
        if self.pos >= self.buf.len() {
            return Ok(None);
        }
        let offset = self.base + self.pos;
        let key = self.varint()?;
        let v = match key & 7 {
            0 => Value::Int(self.varint()?),
            1 => {
                let b = self.take(8)?;
                Value::Int(u64::from_le_bytes([
                    b[0], b[1], b[2], b[3], b[4], b[5], b[6], b[7],
                ]))
            }
            2 => {
                let n = self.varint()?;
                Value::Bytes(self.take(n)?)
            }
            5 => {
                let b = self.take(4)?;
                Value::Int(u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as u64)
            }
            w => {
                return Err(DecodeError::UnsupportedWireType {
                    wire_type: w,
                    offset,
                })
            }
        };
        Ok(Some((key >> 3, v)))
    }
}

enum Value<'a> {
    Int(u64),
    Bytes(&'a [u8]),
}

/// foxglove NumericType → PointField datatype.
fn datatype(t: u64) -> Result<u8, DecodeError> {
    Ok(match t {
        1 => UINT8,
        2 => INT8,
        3 => UINT16,
        4 => INT16,
        5 => UINT32,
        6 => INT32,
        7 => FLOAT32,
        8 => FLOAT64,
        _ => return Err(DecodeError::UnknownNumericType(t)),
    })
}

fn text(b: &[u8], field: &'static str) -> Result<String, DecodeError> {
    String::from_utf8(b.to_vec()).map_err(|_| DecodeError::NotUtf8 { field })
}

/// Decodes a `foxglove.PointCloud` message.
pub fn decode(bytes: &[u8]) -> Result<PointCloud2, DecodeError> {
    let mut r = Reader {
        buf: bytes,
        pos: 0,
        base: 0,
    };
    let (mut sec, mut nsec, mut frame_id, mut stride, mut fields, mut data) =
        (0i64, 0u32, String::new(), 0u32, Vec::new(), Vec::new());
    while let Some((num, v)) = r.field()? {
        match (num, v) {
            (1, Value::Bytes(b)) => {
                let mut t = r.nested(b);
                while let Some((n, v)) = t.field()? {
                    match (n, v) {
                        (1, Value::Int(s)) => sec = s as i64,
                        (2, Value::Int(ns)) => nsec = ns as u32,
                        _ => {}
                    }
                }
            }
            (2, Value::Bytes(b)) => frame_id = text(b, "frame_id")?,
            (4, Value::Int(s)) => {
                stride = u32::try_from(s).map_err(|_| DecodeError::StrideTooLarge(s))?
            }
            (5, Value::Bytes(b)) => {
                let mut f = r.nested(b);
                let (mut name, mut offset, mut dt) = (String::new(), 0u32, 0u8);
                while let Some((n, v)) = f.field()? {
                    match (n, v) {
                        (1, Value::Bytes(s)) => name = text(s, "field name")?,
                        (2, Value::Int(o)) => {
                            offset = u32::try_from(o).map_err(|_| DecodeError::OffsetTooLarge(o))?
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
        return Err(DecodeError::ZeroStride);
    }
    let points = data.len() / stride as usize;
    let width = u32::try_from(points).map_err(|_| DecodeError::TooManyPoints(points))?;
    let row_step = stride.checked_mul(width).ok_or(DecodeError::RowOverflow {
        stride,
        points: width,
    })?;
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
        let scan = crate::core::scan::Scan {
            x: vec![1.0, 2.0],
            y: vec![3.0, 4.0],
            z: vec![5.0, 6.0],
            intensity: vec![0.5, 0.25],
            ..Default::default()
        };
        let mut msg = crate::input::formats::fields::from_scan_xyzi(&scan, "lidar", 3);
        msg.is_dense = false;
        let bytes = encode(&msg);
        let back = decode(&bytes).unwrap();
        assert_eq!(back, msg);
        assert_eq!(back.to_scan().unwrap().0, scan);
        for cut in 0..bytes.len() - 1 {
            if let Ok(m) = decode(&bytes[..cut]) {
                let _ = m.to_scan();
            }
        }
    }
}
