//! `sensor_msgs/PointCloud2` in its two ROS wire encodings: ROS 2 CDR (with its 4-byte
//! encapsulation header and alignment) and ROS 1 serialisation (packed little-endian), decoded into
//! the shared [`PointCloud2`] of [`crate::input::formats::fields`], where its field layout is converted to a
//! scan. Every length is checked, so hostile bytes give an error, never a panic. Encoders exist for
//! tests and recording writers.

// The shared cloud and field types, also named from here (their home is `fields`).
pub use super::fields::{
    from_scan_xyzi, Encoding, LayoutError, PointCloud2, PointField, FLOAT32, FLOAT64, INT16, INT32,
    INT8, UINT16, UINT32, UINT8,
};

/// The two ROS wire encodings of a PointCloud2.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Wire {
    /// ROS 2 CDR (`cdr`), either byte order
    Cdr,
    /// ROS 1 serialisation (`ros1`)
    Ros1,
}

pub use crate::core::error::decode::PointCloud2Error as DecodeError;

struct Cursor<'a> {
    buf: &'a [u8],
    pos: usize,
    origin: usize,
    big: bool,
    aligned: bool,
}

impl<'a> Cursor<'a> {
    fn take(&mut self, n: usize) -> Result<&'a [u8], DecodeError> {
        let end = self.pos.checked_add(n).filter(|&e| e <= self.buf.len());
        match end {
            Some(end) => {
                let s = &self.buf[self.pos..end];
                self.pos = end;
                Ok(s)
            }
            None => Err(DecodeError::Truncated {
                needs: n,
                offset: self.pos,
                len: self.buf.len(),
            }),
        }
    }
    fn align(&mut self, n: usize) {
        if self.aligned {
            let off = self.pos - self.origin;
            self.pos += (n - off % n) % n;
        }
    }
    fn u8(&mut self) -> Result<u8, DecodeError> {
        Ok(self.take(1)?[0])
    }
    fn u32(&mut self) -> Result<u32, DecodeError> {
        self.align(4);
        let s = self.take(4)?;
        let b = [s[0], s[1], s[2], s[3]];
        Ok(if self.big {
            u32::from_be_bytes(b)
        } else {
            u32::from_le_bytes(b)
        })
    }
    fn string(&mut self, field: &'static str) -> Result<String, DecodeError> {
        let len = self.u32()? as usize;
        let bytes = self.take(len)?;
        let bytes = if self.aligned {
            bytes.strip_suffix(&[0]).unwrap_or(bytes)
        } else {
            bytes
        };
        String::from_utf8(bytes.to_vec()).map_err(|_| DecodeError::NotUtf8 { field })
    }
}

/// Decodes a message payload.
pub fn decode(bytes: &[u8], wire: Wire) -> Result<PointCloud2, DecodeError> {
    let mut c = match wire {
        Wire::Cdr => {
            if bytes.len() < 4 {
                return Err(DecodeError::NoEncapsulation { len: bytes.len() });
            }
            let big = match (bytes[0], bytes[1]) {
                (0, 0) => true,
                (0, 1) => false,
                (a, b) => return Err(DecodeError::UnsupportedEncapsulation([a, b])),
            };
            Cursor {
                buf: bytes,
                pos: 4,
                origin: 4,
                big,
                aligned: true,
            }
        }
        Wire::Ros1 => Cursor {
            buf: bytes,
            pos: 0,
            origin: 0,
            big: false,
            aligned: false,
        },
    };
    let (stamp_sec, stamp_nsec) = match wire {
        Wire::Cdr => (c.u32()? as i32 as i64, c.u32()?),
        Wire::Ros1 => {
            let _seq = c.u32()?;
            (c.u32()? as i64, c.u32()?)
        }
    };
    let frame_id = c.string("frame_id")?;
    let height = c.u32()?;
    let width = c.u32()?;
    let nfields = c.u32()? as usize;
    if nfields > 1024 {
        return Err(DecodeError::TooManyFields(nfields));
    }
    let mut fields = Vec::with_capacity(nfields);
    for _ in 0..nfields {
        let name = c.string("field name")?;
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

/// Encodes the message in `wire` (little-endian CDR for ROS 2).
pub fn encode(msg: &PointCloud2, wire: Wire) -> Vec<u8> {
    let mut out = Vec::new();
    let origin = if wire == Wire::Cdr {
        out.extend_from_slice(&[0, 1, 0, 0]);
        4
    } else {
        0
    };
    let aligned = wire == Wire::Cdr;
    let align = |out: &mut Vec<u8>, n: usize| {
        if aligned {
            while !(out.len() - origin).is_multiple_of(n) {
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
    if wire == Wire::Ros1 {
        u32w(&mut out, 0);
    }
    u32w(&mut out, msg.stamp_sec as u32);
    u32w(&mut out, msg.stamp_nsec);
    strw(&mut out, &msg.frame_id);
    u32w(&mut out, msg.height);
    u32w(&mut out, msg.width);
    u32w(&mut out, msg.fields.len() as u32);
    for f in &msg.fields {
        strw(&mut out, &f.name);
        u32w(&mut out, f.offset);
        out.push(f.datatype);
        u32w(&mut out, f.count);
    }
    out.push(msg.is_bigendian as u8);
    u32w(&mut out, msg.point_step);
    u32w(&mut out, msg.row_step);
    u32w(&mut out, msg.data.len() as u32);
    out.extend_from_slice(&msg.data);
    out.push(msg.is_dense as u8);
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::core::scan::Scan;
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
        for wire in [Wire::Cdr, Wire::Ros1] {
            let back = decode(&encode(&msg, wire), wire).unwrap();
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
        let bytes = encode(&from_scan_xyzi(&scan, "velo", 7), Wire::Cdr);
        for cut in 0..bytes.len() - 1 {
            let r = decode(&bytes[..cut], Wire::Cdr).map(|m| m.to_scan());
            assert!(!matches!(r, Ok(Ok(_))), "cut at {cut} decoded");
        }
    }
}
