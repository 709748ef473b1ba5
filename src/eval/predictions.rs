//! Prediction files, in the layouts the benchmarks' own tools read and their submissions use:
//! SemanticKITTI `DIR/sequences/SS/predictions/FFFFFF.label` (u32, the raw id in the low 16 bits,
//! read through the learning map, as semantic-kitti-api's `evaluate_semantics.py` does) and
//! nuScenes `DIR/lidarseg/<split>/<sample_data_token>_lidarseg.bin` (u8 challenge classes
//! 1…16, as the devkit's `LidarSegEval` reads them; any `<split>` folder is accepted when
//! reading), plus `DIR/<split>/submission.json` with the devkit's `meta` block when writing.

use crate::core::error::{Advice, Error, Result};
use crate::core::kind::Kind;
use crate::input::dataset::{Dataset, ScanRef};
use crate::input::labels::ClassIndexing;
use std::collections::HashMap;
use std::path::{Path, PathBuf};

/// Where the prediction files of a dataset are.
pub struct PredictionDir {
    root: PathBuf,
    /// the folder with its links resolved; None: links out of it are followed
    canonical: Option<PathBuf>,
    kind: Kind,
    /// nuScenes: file name -> path, over every `lidarseg/<split>/` folder
    nuscenes: HashMap<String, PathBuf>,
    /// nuScenes: the `lidarseg/<split>/` folders, sorted
    split_dirs: Vec<PathBuf>,
}

/// `SS` and `FFFFFF` of a KITTI scan id `SS/FFFFFF` (a single-file root has no sequence).
fn kitti_parts(scan: &ScanRef) -> (&str, &str) {
    match scan.id.split_once('/') {
        Some((s, f)) => (s, f),
        None => ("00", scan.id.as_str()),
    }
}

/// A prediction folder without its layout's top folder `top`. Where `root` is that folder or
/// one of the `depth - 1` below it (`DIR/sequences/00`, `DIR/lidarseg/val`, however spelled: `.`,
/// `..`, a link), the error names the DIR meant.
fn no_layout_folder(root: &Path, top: &str, depth: usize, layout: &str) -> Error {
    let dir = crate::input::paths::folder_meant(root, top, depth);
    Error::invalid(
        root,
        format!(
            "holds no {top}/ folder: {layout}{}",
            dir.map_or(String::new(), |d| format!("; here DIR is {}", d.display()))
        ),
    )
}

impl PredictionDir {
    /// Opens `root` for the scans of `ds`: it must be a folder; for nuScenes its
    /// `lidarseg/*/` folders are listed once. A prediction file or folder whose links lead out of
    /// `root` is refused, as a dataset's are, unless `follow_symlinks`.
    pub fn open(root: &Path, ds: &Dataset, follow_symlinks: bool) -> Result<Self> {
        if !root.is_dir() {
            return Err(Error::invalid(root, "not a folder of prediction files"));
        }
        let canonical = if follow_symlinks {
            None
        } else {
            Some(std::fs::canonicalize(root).map_err(|e| Error::io(root, e))?)
        };
        let mut nuscenes = HashMap::new();
        let mut split_dirs = Vec::new();
        match ds.kind {
            Kind::NuScenes => {
                let seg = root.join("lidarseg");
                if !seg.is_dir() {
                    return Err(no_layout_folder(
                        root,
                        "lidarseg",
                        2,
                        "nuScenes predictions are read from DIR/lidarseg/<split>/<sample_data_token>_lidarseg.bin",
                    ));
                }
                let splits = std::fs::read_dir(&seg).map_err(|e| Error::io(&seg, e))?;
                let mut dirs: Vec<PathBuf> = splits
                    .filter_map(|e| e.ok().map(|e| e.path()))
                    .filter(|p| p.is_dir())
                    .collect();
                dirs.sort();
                for d in &dirs {
                    for e in std::fs::read_dir(d).map_err(|e| Error::io(d, e))? {
                        let p = e.map_err(|e| Error::io(d, e))?.path();
                        if let Some(name) = p.file_name().and_then(|n| n.to_str()) {
                            if let Some(first) = nuscenes.insert(name.to_string(), p.clone()) {
                                return Err(Error::invalid(
                                    &p,
                                    format!(
                                        "a second prediction of this scan (the other is {})",
                                        first.display()
                                    ),
                                ));
                            }
                        }
                    }
                }
                split_dirs = dirs;
            }
            Kind::SemanticKitti | Kind::ScribbleKitti => {
                if !root.join("sequences").is_dir() {
                    return Err(no_layout_folder(
                        root,
                        "sequences",
                        3,
                        "SemanticKITTI predictions are read from DIR/sequences/SS/predictions/FFFFFF.label",
                    ));
                }
            }
            Kind::Mcap => {
                return Err(Error::Unsupported {
                    what: "prediction files",
                    dataset: ds.kind,
                    supported: "SemanticKITTI and nuScenes layouts",
                })
            }
        }
        Ok(PredictionDir {
            root: root.to_path_buf(),
            canonical,
            kind: ds.kind,
            nuscenes,
            split_dirs,
        })
    }

    /// The file of one scan's predictions (it may not exist), refused where it exists and its
    /// links lead out of the prediction folder.
    pub fn path(&self, scan: &ScanRef) -> Result<PathBuf> {
        let path = self.layout_path(scan);
        if let (Some(root), Ok(resolved)) = (&self.canonical, std::fs::canonicalize(&path)) {
            if !resolved.starts_with(root) {
                return Err(Error::advised(
                    &path,
                    format!(
                        "leads outside the prediction folder {} (to {})",
                        self.root.display(),
                        resolved.display()
                    ),
                    Advice::FollowSymlinks,
                ));
            }
        }
        Ok(path)
    }

    /// The scan's file where it exists; a missing nuScenes file is named in the one split folder
    /// there is, or else in the folder of the scan's own split.
    fn layout_path(&self, scan: &ScanRef) -> PathBuf {
        match self.kind {
            Kind::NuScenes => {
                let name = format!("{}_lidarseg.bin", scan.id);
                self.nuscenes
                    .get(&name)
                    .cloned()
                    .unwrap_or_else(|| match &self.split_dirs[..] {
                        [only] => only.join(name),
                        _ => self
                            .root
                            .join("lidarseg")
                            .join(scan.subset.name())
                            .join(name),
                    })
            }
            _ => {
                let (seq, frame) = kitti_parts(scan);
                self.root
                    .join("sequences")
                    .join(seq)
                    .join("predictions")
                    .join(format!("{frame}.label"))
            }
        }
    }

    /// Reads one scan's predictions as classes 0..=C (lasermix indexing); a missing file, a
    /// count other than `points`, an unknown raw id or a nuScenes class outside 1…16 is an
    /// error naming the file.
    pub fn read(&self, ds: &Dataset, scan: &ScanRef, points: usize) -> Result<Vec<u8>> {
        let path = self.path(scan)?;
        if std::fs::symlink_metadata(&path).is_err() {
            return Err(Error::invalid(
                &path,
                format!("no prediction file for scan {}", scan.id),
            ));
        }
        match self.kind {
            Kind::NuScenes => crate::input::formats::nuscenes::read_predictions(
                &path,
                points,
                ds.label_map.num_classes(),
            ),
            _ => {
                let raw = crate::input::formats::kitti::read_label(&path, points)?;
                ds.label_map.map_labels(&raw, &path, ClassIndexing::Ignore0)
            }
        }
    }
}

/// The classes of the points a scan kept (`kept`: their indices in the file) laid over the
/// file's `total` points; a dropped point is 0, the ignore class.
pub fn spread_over(classes: &[u8], kept: &[u32], total: usize) -> Vec<u8> {
    let mut all = vec![0u8; total];
    for (&c, &i) in classes.iter().zip(kept) {
        all[i as usize] = c;
    }
    all
}

/// The classes of the points a scan kept (`kept`: their indices in the file) from a file's
/// per-point classes.
pub fn gather(all: &[u8], kept: &[u32]) -> Vec<u8> {
    kept.iter().map(|&i| all[i as usize]).collect()
}

/// Writes prediction files under `root` in the layout [`PredictionDir`] reads.
pub struct PredictionWriter {
    root: PathBuf,
    kind: Kind,
}

/// The `meta` block of a nuScenes-lidarseg `submission.json`.
pub fn submission_json() -> serde_json::Value {
    serde_json::json!({"meta": {
        "use_camera": false,
        "use_lidar": true,
        "use_radar": false,
        "use_map": false,
        "use_external": false
    }})
}

impl PredictionWriter {
    /// A writer for a dataset of kind `kind` under `root` (nothing is created yet); MCAP, which
    /// has no prediction layout, is refused.
    pub fn new(root: &Path, kind: Kind) -> Result<Self> {
        if kind == Kind::Mcap {
            return Err(Error::Unsupported {
                what: "prediction files",
                dataset: kind,
                supported: "SemanticKITTI and nuScenes layouts",
            });
        }
        Ok(PredictionWriter {
            root: root.to_path_buf(),
            kind,
        })
    }

    /// Writes one scan's classes (0..=C): SemanticKITTI raw ids through `learning_map_inv`;
    /// nuScenes the class byte (never 0: callers predict no ignore for nuScenes). `kept` (where
    /// points were dropped on loading: each point's index in the file, and the file's count)
    /// lays the classes over the file's points, so that the file holds one per point as the
    /// benchmarks read it: a dropped point is predicted as the ignore class (SemanticKITTI) —
    /// nuScenes has none, and such a scan is refused.
    pub fn write(
        &self,
        ds: &Dataset,
        scan: &ScanRef,
        classes: &[u8],
        kept: Option<&(Vec<u32>, usize)>,
    ) -> Result<PathBuf> {
        let spread;
        let classes = match kept {
            None => classes,
            Some((kept, total)) => {
                if self.kind == Kind::NuScenes {
                    return Err(Error::invalid(
                        scan.points_path(),
                        format!(
                            "{} of its {total} points were dropped on loading (a non-finite value, or \
                             at the origin) and have no prediction, and a nuScenes prediction file \
                             holds a class of 1 to 16 for every point",
                            total - kept.len()
                        ),
                    ));
                }
                spread = spread_over(classes, kept, *total);
                &spread
            }
        };
        match self.kind {
            Kind::NuScenes => {
                let path = self
                    .root
                    .join("lidarseg")
                    .join(scan.subset.name())
                    .join(format!("{}_lidarseg.bin", scan.id));
                if classes.contains(&0) {
                    return Err(Error::invalid(
                        &path,
                        "a nuScenes prediction of the ignore class (0) cannot be written",
                    ));
                }
                crate::core::atomic::write(&path, classes)?;
                let sub = self.root.join(scan.subset.name()).join("submission.json");
                if !sub.exists() {
                    let text = serde_json::to_string_pretty(&submission_json())
                        .expect("a JSON value serializes");
                    crate::core::atomic::write(&sub, text.as_bytes())?;
                }
                Ok(path)
            }
            _ => {
                let (seq, frame) = kitti_parts(scan);
                let path = self
                    .root
                    .join("sequences")
                    .join(seq)
                    .join("predictions")
                    .join(format!("{frame}.label"));
                let inv = &ds.label_map.learning_map_inv;
                let raw: Vec<u32> = classes
                    .iter()
                    .map(|&c| inv.get(c as usize).copied().unwrap_or(0))
                    .collect();
                crate::input::formats::kitti::write_label(&path, &raw)?;
                Ok(path)
            }
        }
    }
}
