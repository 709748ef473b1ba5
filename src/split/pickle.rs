//! A minimal pickle (protocol 2) writer for the info files mmdet3d loads: dicts, lists, strings,
//! ints, floats, bools and None. Keys keep their insertion order, as Python dicts do.

/// A Python value.
#[derive(Clone, Debug, PartialEq)]
pub enum Py {
    None,
    Bool(bool),
    Int(i64),
    Float(f64),
    Str(String),
    List(Vec<Py>),
    Dict(Vec<(String, Py)>),
}

impl Py {
    pub fn s(v: impl Into<String>) -> Py {
        Py::Str(v.into())
    }
    pub fn dict(items: Vec<(&str, Py)>) -> Py {
        Py::Dict(items.into_iter().map(|(k, v)| (k.to_string(), v)).collect())
    }
}

const BATCH: usize = 1000;

fn put(v: &Py, out: &mut Vec<u8>) {
    match v {
        Py::None => out.push(b'N'),
        Py::Bool(true) => out.push(0x88),
        Py::Bool(false) => out.push(0x89),
        Py::Int(i) => {
            if (0..256).contains(i) {
                out.extend_from_slice(&[b'K', *i as u8]);
            } else if (i32::MIN as i64..=i32::MAX as i64).contains(i) {
                out.push(b'J');
                out.extend_from_slice(&(*i as i32).to_le_bytes());
            } else {
                // LONG1: little-endian two's complement, 8 bytes
                out.extend_from_slice(&[0x8a, 8]);
                out.extend_from_slice(&i.to_le_bytes());
            }
        }
        Py::Float(f) => {
            out.push(b'G');
            out.extend_from_slice(&f.to_be_bytes());
        }
        Py::Str(s) => {
            out.push(b'X');
            out.extend_from_slice(&(s.len() as u32).to_le_bytes());
            out.extend_from_slice(s.as_bytes());
        }
        Py::List(items) => {
            out.push(b']');
            for chunk in items.chunks(BATCH) {
                out.push(b'(');
                chunk.iter().for_each(|x| put(x, out));
                out.push(b'e');
            }
        }
        Py::Dict(items) => {
            out.push(b'}');
            for chunk in items.chunks(BATCH) {
                out.push(b'(');
                for (k, x) in chunk {
                    put(&Py::Str(k.clone()), out);
                    put(x, out);
                }
                out.push(b'u');
            }
        }
    }
}

/// The pickle bytes of `v`.
pub fn dumps(v: &Py) -> Vec<u8> {
    let mut out = vec![0x80, 2];
    put(v, &mut out);
    out.push(b'.');
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn encodes_the_protocol_2_opcodes() {
        assert_eq!(dumps(&Py::Int(5)), vec![0x80, 2, b'K', 5, b'.']);
        assert_eq!(dumps(&Py::List(vec![])), vec![0x80, 2, b']', b'.']);
        let d = dumps(&Py::dict(vec![("a", Py::s("b"))]));
        assert_eq!(
            d,
            vec![0x80, 2, b'}', b'(', b'X', 1, 0, 0, 0, b'a', b'X', 1, 0, 0, 0, b'b', b'u', b'.']
        );
    }
}
