//! NumPy `.npy` (format 1.0) writing, straight from memory: the arrays of the cache open with
//! `np.load(path, mmap_mode="r")`. Data are little-endian and C-ordered. [`parse_header`] checks
//! that a header lies within its file (reading arrays back is [`crate::output::cache::reader`]'s job).

use crate::core::error::{Error, Result};
use std::path::Path;

mod sealed {
    /// Only the primitive numbers below are elements (`write` relies on it).
    pub trait Sealed {}
}

/// An element type lasermix writes: a primitive number (see [`write`](fn@write)).
pub trait Element: Copy + sealed::Sealed {
    /// its NumPy dtype descriptor (`<f4`, `|u1`, ...)
    const DESCR: &'static str;
    /// Appends its little-endian bytes to `out`.
    fn put(self, out: &mut Vec<u8>);
}
macro_rules! element {
    ($t:ty, $d:expr) => {
        impl sealed::Sealed for $t {}
        impl Element for $t {
            const DESCR: &'static str = $d;
            fn put(self, out: &mut Vec<u8>) {
                out.extend_from_slice(&self.to_le_bytes());
            }
        }
    };
}
element!(f32, "<f4");
element!(i32, "<i4");
element!(u8, "|u1");
element!(u16, "<u2");
element!(u32, "<u4");

/// The header of a `.npy` file, padded so that the data start on a 64-byte boundary.
pub fn header(descr: &str, shape: &[usize]) -> Vec<u8> {
    let dims = match shape.len() {
        1 => format!("({},)", shape[0]),
        _ => format!(
            "({})",
            shape
                .iter()
                .map(|d| d.to_string())
                .collect::<Vec<_>>()
                .join(", ")
        ),
    };
    let dict = format!("{{'descr': '{descr}', 'fortran_order': False, 'shape': {dims}, }}");
    let unpadded = 10 + dict.len() + 1;
    let total = unpadded.div_ceil(64) * 64;
    let mut out = Vec::with_capacity(total);
    out.extend_from_slice(b"\x93NUMPY\x01\x00");
    out.extend_from_slice(&((total - 10) as u16).to_le_bytes());
    out.extend_from_slice(dict.as_bytes());
    out.resize(total - 1, b' ');
    out.push(b'\n');
    out
}

/// The bytes of a whole `.npy` file holding `data` with `shape`.
pub fn encode<T: Element>(shape: &[usize], data: &[T]) -> Vec<u8> {
    debug_assert_eq!(shape.iter().product::<usize>(), data.len());
    let mut out = header(T::DESCR, shape);
    out.reserve(std::mem::size_of_val(data));
    for &v in data {
        v.put(&mut out);
    }
    out
}

/// Writes `data` as a `.npy` file atomically, straight from memory on little-endian machines.
pub fn write<T: Element>(path: &Path, shape: &[usize], data: &[T]) -> Result<()> {
    if cfg!(target_endian = "big") {
        return crate::core::atomic::write(path, &encode(shape, data));
    }
    // SAFETY: every `Element` is a primitive number (no padding, every byte initialised); its
    // in-memory bytes on a little-endian machine are exactly the `.npy` data.
    let bytes = unsafe {
        std::slice::from_raw_parts(data.as_ptr().cast::<u8>(), std::mem::size_of_val(data))
    };
    debug_assert_eq!(shape.iter().product::<usize>(), data.len());
    let head = header(T::DESCR, shape);
    crate::core::atomic::write_with(path, |w| {
        w.write_all(&head)?;
        w.write_all(bytes)
    })
}

/// A parsed `.npy` header: dtype descriptor, shape and where the data start.
#[derive(Debug, Clone, PartialEq)]
pub struct Header {
    /// the dtype descriptor, as written (`<f4`, `|u1`, ...)
    pub descr: String,
    /// the array's dimensions (empty for a 0-d array)
    pub shape: Vec<usize>,
    /// the byte offset of the data from the start of the file
    pub data_offset: usize,
}

/// Reads the header of `.npy` bytes (format 1.0 or 2.0).
pub fn parse_header(path: &Path, bytes: &[u8]) -> Result<Header> {
    let bad = |m: &str| Error::invalid(path, format!("not a .npy file: {m}"));
    if bytes.len() < 10 || &bytes[..6] != b"\x93NUMPY" {
        return Err(bad("missing magic"));
    }
    let (len, start) = match bytes[6] {
        1 => (u16::from_le_bytes([bytes[8], bytes[9]]) as usize, 10),
        _ if bytes.len() >= 12 => (
            u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]) as usize,
            12,
        ),
        _ => return Err(bad("short header")),
    };
    let text = bytes
        .get(start..start + len)
        .ok_or_else(|| bad("short header"))?;
    let text = std::str::from_utf8(text).map_err(|_| bad("header is not text"))?;
    let descr = text
        .split("'descr':")
        .nth(1)
        .and_then(|s| s.split('\'').nth(1))
        .ok_or_else(|| bad("no descr"))?
        .to_string();
    let shape_txt = text
        .split("'shape':")
        .nth(1)
        .and_then(|s| s.split('(').nth(1))
        .and_then(|s| s.split(')').next())
        .ok_or_else(|| bad("no shape"))?;
    let shape = shape_txt
        .split(',')
        .map(str::trim)
        .filter(|s| !s.is_empty())
        .map(|s| s.parse::<usize>().map_err(|_| bad("bad shape")))
        .collect::<Result<Vec<_>>>()?;
    Ok(Header {
        descr,
        shape,
        data_offset: start + len,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn written_files_equal_the_encoded_bytes() {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("a.npy");
        write(&p, &[2, 2], &[1.5f32, -1.0, 3.25, 1e-30]).unwrap();
        assert_eq!(
            std::fs::read(&p).unwrap(),
            encode(&[2, 2], &[1.5f32, -1.0, 3.25, 1e-30])
        );
        write(&p, &[3], &[-7i32, 0, 1 << 30]).unwrap();
        assert_eq!(
            std::fs::read(&p).unwrap(),
            encode(&[3], &[-7i32, 0, 1 << 30])
        );
        write(&p, &[2], &[65535u16, 258]).unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), encode(&[2], &[65535u16, 258]));
        write(&p, &[2], &[9u8, 255]).unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), encode(&[2], &[9u8, 255]));
    }
    #[test]
    fn header_is_64_aligned_and_parses_back() {
        let bytes = encode(&[5, 64, 2048], &vec![0f32; 5 * 64 * 2048]);
        let h = parse_header(Path::new("x.npy"), &bytes).unwrap();
        assert_eq!(h.data_offset % 64, 0);
        assert_eq!(h.descr, "<f4");
        assert_eq!(h.shape, vec![5, 64, 2048]);
        assert_eq!(bytes.len() - h.data_offset, 5 * 64 * 2048 * 4);
        let one = encode(&[3], &[1u8, 2, 3]);
        assert_eq!(
            parse_header(Path::new("y.npy"), &one).unwrap().shape,
            vec![3]
        );
    }
}
