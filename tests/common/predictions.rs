//! Prediction files for generated datasets, as `eval --predictions` reads them: each scan's labels
//! with a seeded quarter of the points changed.

use lasermix::core::kind::Kind;
use std::path::{Path, PathBuf};

/// A splitmix64 stream: which points a prediction gets wrong.
pub struct Mix(pub u64);
impl Mix {
    pub fn below(&mut self, n: u64) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        (z ^ (z >> 31)) % n
    }
}

/// Prediction files for every scan of `root`: its labels with a seeded quarter of the points
/// changed (raw SemanticKITTI ids in `sequences/SS/predictions/FFFFFF.label`, nuScenes classes
/// 1..16 in `lidarseg/val/<token>_lidarseg.bin`); the scan ids.
pub fn predictions(root: &Path, out: &Path) -> Vec<String> {
    let ds = lasermix::input::dataset::Dataset::open(root, &Default::default()).unwrap();
    let mut rng = Mix(ds.scans.len() as u64);
    let raw_ids: Vec<u32> = ds.label_map.learning_map.keys().copied().collect();
    for r in &ds.scans {
        let gt = std::fs::read(r.labels.as_ref().expect("synth labels every scan")).unwrap();
        let (path, bytes): (PathBuf, Vec<u8>) = if ds.kind == Kind::NuScenes {
            let pred = nuscenes_prediction(&ds, &gt, &mut rng);
            (
                out.join("lidarseg/val")
                    .join(format!("{}_lidarseg.bin", r.id)),
                pred,
            )
        } else {
            let pred: Vec<u8> = gt
                .chunks_exact(4)
                .flat_map(|b| {
                    let v = u32::from_le_bytes([b[0], b[1], b[2], b[3]]);
                    let p = if rng.below(4) == 0 {
                        raw_ids[rng.below(raw_ids.len() as u64) as usize]
                    } else {
                        v
                    };
                    p.to_le_bytes()
                })
                .collect();
            let (seq, frame) = r.id.split_once('/').unwrap();
            (
                out.join("sequences")
                    .join(seq)
                    .join("predictions")
                    .join(format!("{frame}.label")),
                pred,
            )
        };
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        std::fs::write(&path, bytes).unwrap();
    }
    ds.scans.iter().map(|r| r.id.clone()).collect()
}

/// A nuScenes prediction of the fine labels `fine` (u8 ids) of a scan of `ds`: each point's class,
/// a seeded quarter of them (and every ignored point) replaced by a class drawn from 1..=16.
pub fn nuscenes_prediction(
    ds: &lasermix::input::dataset::Dataset,
    fine: &[u8],
    rng: &mut Mix,
) -> Vec<u8> {
    fine.iter()
        .map(|&f| {
            let c = ds.label_map.class_of(f as u32).unwrap();
            if c == 0 || rng.below(4) == 0 {
                1 + rng.below(16) as u8
            } else {
                c
            }
        })
        .collect()
}
