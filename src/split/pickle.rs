//! mmdet3d info pickles (protocol 2) as typed structs, written and read with `serde-pickle`.
//!
//! The bytes are those Python's own pickler would write for the same dicts without memoization,
//! and those lasermix wrote before it used `serde-pickle`: dicts keep their field order, small
//! non-negative ints are `BININT1`, others `BININT` (or `LONG1` beyond 32 bits), floats
//! `BINFLOAT`, strings `BINUNICODE`, lists appended in batches of 1000.

use serde::{Deserialize, Serialize, Serializer};

/// A Python int written as pickle writes it: `BININT1` below 256, else `BININT` or `LONG1`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct PyInt(pub i64);

impl Serialize for PyInt {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match u8::try_from(self.0) {
            Ok(b) => s.serialize_u8(b),
            Err(_) => s.serialize_i64(self.0),
        }
    }
}

/// `metainfo` of a SemanticKITTI or ScribbleKITTI info file.
#[derive(Clone, Debug, Serialize)]
pub struct KittiMeta {
    /// `DATASET`: `SemanticKITTI` or `ScribbleKITTI`
    #[serde(rename = "DATASET")]
    pub dataset: &'static str,
}

/// `metainfo` of a nuScenes info file.
#[derive(Clone, Debug, Serialize)]
pub struct NuScenesMeta {
    /// `nuscenes`
    pub dataset: &'static str,
    /// the nuScenes release: `v1.0-trainval`
    pub version: &'static str,
    /// the mmdet3d info format's version: `1.1`
    pub info_version: &'static str,
}

/// `lidar_points` of a KITTI entry (this field order).
#[derive(Clone, Debug, Serialize)]
pub struct KittiPoints {
    /// the point file, relative to the dataset root
    pub lidar_path: String,
    /// values per point: 4 (x, y, z, remission)
    pub num_pts_feats: PyInt,
}

/// `lidar_points` of a nuScenes entry (this field order).
#[derive(Clone, Debug, Serialize)]
pub struct NuScenesPoints {
    /// values per point: 5 (x, y, z, intensity, ring)
    pub num_pts_feats: PyInt,
    /// the point file's name, without its folder
    pub lidar_path: String,
}

/// One `data_list` entry of a KITTI info file.
#[derive(Clone, Debug, Serialize)]
pub struct KittiEntry {
    /// the point file
    pub lidar_points: KittiPoints,
    /// the label file relative to the dataset root (where it would be, for a scan without one)
    pub pts_semantic_mask_path: String,
    /// sequence and frame numbers run together, without leading zeros (`08`, `000123` → `8123`)
    pub sample_id: String,
}

/// One `data_list` entry of a nuScenes info file.
#[derive(Clone, Debug, Serialize)]
pub struct NuScenesEntry {
    /// the scan's index in the dataset (0-based)
    pub sample_idx: PyInt,
    /// the sample token (empty where the scan has none)
    pub token: String,
    /// the scan's time in seconds (0 where unknown)
    pub timestamp: f64,
    /// the point file
    pub lidar_points: NuScenesPoints,
    /// the lidarseg label file relative to the dataset root; None (left out) without labels
    #[serde(skip_serializing_if = "Option::is_none")]
    pub pts_semantic_mask_path: Option<String>,
}

/// An info file: `{'metainfo': ..., 'data_list': [...]}`.
#[derive(Clone, Debug, Serialize)]
pub struct Infos<M, E> {
    /// the dataset's `metainfo` dict
    pub metainfo: M,
    /// one entry per scan, in list order
    pub data_list: Vec<E>,
}

/// The pickle bytes of an info file.
pub fn dumps<M: Serialize, E: Serialize>(infos: &Infos<M, E>) -> Vec<u8> {
    let mut out = serde_pickle::to_vec(infos, serde_pickle::SerOptions::new().proto_v2())
        .expect("plain dicts, lists, strings and numbers always pickle");
    // serde-pickle opens a new batch after every 1000th item, so a list of 1000·k items ends in
    // an empty one (MARK APPENDS), which Python's pickler does not write. `data_list` is the last
    // value, so that batch is the one before the final SETITEMS, STOP.
    let n = infos.data_list.len();
    if n > 0 && n.is_multiple_of(1000) && out.ends_with(b"e(eu.") {
        let at = out.len() - 4;
        out.drain(at..at + 2);
    }
    out
}

/// `lidar_points` as read: only the path matters.
#[derive(Clone, Debug, Deserialize)]
pub struct PointsIn {
    /// the point file's path, as stored
    pub lidar_path: String,
}

/// A `data_list` entry as read, of any dataset; other fields are ignored.
#[derive(Clone, Debug, Deserialize)]
pub struct EntryIn {
    /// the point file
    pub lidar_points: PointsIn,
    /// the nuScenes sample token; None where the entry has none (KITTI)
    #[serde(default)]
    pub token: Option<String>,
}

#[derive(Deserialize)]
struct InfosIn {
    data_list: Vec<EntryIn>,
}

/// The `data_list` entries of an info pickle (mmdet3d's v2 format: a dict with `data_list`).
pub fn loads(bytes: &[u8]) -> Result<Vec<EntryIn>, String> {
    serde_pickle::from_slice::<InfosIn>(bytes, serde_pickle::DeOptions::new().decode_strings())
        .map(|i| i.data_list)
        .map_err(|e| format!("not an mmdet3d info pickle with a data_list: {e}"))
}

/// Whether `bytes` start like a pickle of protocol 2 or later.
pub fn is_pickle(bytes: &[u8]) -> bool {
    bytes.len() >= 2 && bytes[0] == 0x80 && (2..=5).contains(&bytes[1])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn encodes_the_protocol_2_opcodes() {
        let d = dumps(&Infos {
            metainfo: KittiMeta { dataset: "a" },
            data_list: Vec::<KittiEntry>::new(),
        });
        let mut want = vec![0x80, 2, b'}', b'('];
        want.extend_from_slice(b"X\x08\0\0\0metainfo}(X\x07\0\0\0DATASETX\x01\0\0\0au");
        want.extend_from_slice(b"X\x09\0\0\0data_list]u.");
        assert_eq!(d, want);
        let int = |i| serde_pickle::to_vec(&PyInt(i), serde_pickle::SerOptions::new().proto_v2());
        assert_eq!(int(5).unwrap(), vec![0x80, 2, b'K', 5, b'.']);
        assert_eq!(int(256).unwrap(), vec![0x80, 2, b'J', 0, 1, 0, 0, b'.']);
        assert_eq!(
            int(-1).unwrap(),
            vec![0x80, 2, b'J', 255, 255, 255, 255, b'.']
        );
        let mut long = vec![0x80, 2, 0x8a, 8];
        long.extend_from_slice(&(1i64 << 40).to_le_bytes());
        long.push(b'.');
        assert_eq!(int(1 << 40).unwrap(), long);
    }

    #[test]
    fn lists_of_whole_batches_end_as_pythons_do() {
        for n in [999, 1000, 1001, 2000] {
            let entry = |i: usize| KittiEntry {
                lidar_points: KittiPoints {
                    lidar_path: format!("sequences/00/velodyne/{i:06}.bin"),
                    num_pts_feats: PyInt(4),
                },
                pts_semantic_mask_path: String::new(),
                sample_id: i.to_string(),
            };
            let d = dumps(&Infos {
                metainfo: KittiMeta { dataset: "x" },
                data_list: (0..n).map(entry).collect(),
            });
            let list_start = d.windows(10).position(|w| w == b"data_list]").unwrap() + 10;
            assert_eq!(d[list_start], b'(');
            assert!(d.ends_with(b"eu."), "{n}");
            assert!(!d.ends_with(b"(eu."), "{n}");
            let back = loads(&d).unwrap();
            assert_eq!(back.len(), n);
            assert_eq!(
                back[n - 1].lidar_points.lidar_path,
                entry(n - 1).lidar_points.lidar_path
            );
        }
    }
}
