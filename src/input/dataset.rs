//! Datasets: detecting what a ROOT holds (SemanticKITTI, ScribbleKITTI, a nuScenes dataroot, MCAP
//! recordings, or a single point file), listing its scans in a stable order, and loading one scan
//! with its labels validated against the dataset's label map.

use crate::core::error::Reported;
use crate::core::error::{Error, Result};
use crate::core::kind::{Kind, Source};
use crate::core::scan::Scan;
use crate::input::formats::{kitti, mcap, nuscenes};
use crate::input::labels::LabelMap;
use crate::input::subsets::{self, Subset};
use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};

/// Where a scan's points are and how they are encoded.
#[derive(Clone, Debug, PartialEq)]
pub enum Points {
    /// a KITTI `.bin` (f32 x, y, z, remission per point)
    KittiBin(PathBuf),
    /// a nuScenes `.pcd.bin` (f32 x, y, z, intensity, ring per point)
    PcdBin(PathBuf),
    /// a point-cloud message of an MCAP recording
    Mcap {
        /// the `.mcap` recording
        file: PathBuf,
        /// the message's topic
        topic: String,
        /// index among the point-cloud messages of its topic (0-based, in file order)
        index: usize,
        /// where the message lies, noted when the recording was listed: reading it then unpacks
        /// only its own chunk (None: the recording is streamed up to it)
        at: Option<mcap::MessageAt>,
    },
}

/// The folder of a KITTI-layout sequence that holds ring files ([`ScanRef::ring`]).
pub const RING_DIR: &str = "ring";

/// One scan of a dataset, not yet loaded.
#[derive(Clone, Debug)]
pub struct ScanRef {
    /// `SS/FFFFFF` (KITTI), the sample_data token (nuScenes), `<topic>/<index>` (MCAP)
    pub id: String,
    /// sequence number, scene name, or topic
    pub sequence: String,
    /// order inside its sequence (0-based)
    pub frame: usize,
    /// where its points are
    pub points: Points,
    /// its label file (`.label` or `_lidarseg.bin`); None: unlabeled
    pub labels: Option<PathBuf>,
    /// its ring file, in the KITTI layout: `sequences/SS/ring/FFFFFF.ring` (u16 per point,
    /// little-endian), which `mix` writes beside the outputs of scans with a ring column
    /// (nuScenes, recordings), so that they keep rows by ring; None elsewhere
    pub ring: Option<PathBuf>,
    /// nuScenes sample token (the LaserMix lists name these)
    pub sample_token: Option<String>,
    /// capture time in nanoseconds (nuScenes tables, MCAP log time); None: not known (KITTI,
    /// bare `.pcd.bin` files)
    pub log_time: Option<u64>,
    /// the standard subset of its sequence or scene
    pub subset: Subset,
}

impl ScanRef {
    /// The source files: the points, then the labels and the ring file where there are.
    pub fn source_paths(&self) -> Vec<&Path> {
        std::iter::once(self.points_path())
            .chain(self.labels.as_deref())
            .chain(self.ring.as_deref())
            .collect()
    }
    /// The source files as manifests list them ([`ScanRef::source_paths`] as text).
    pub fn sources(&self) -> Vec<String> {
        self.source_paths()
            .iter()
            .map(|p| p.display().to_string())
            .collect()
    }
    /// The file holding the points (for MCAP, the recording).
    pub fn points_path(&self) -> &Path {
        match &self.points {
            Points::KittiBin(p) | Points::PcdBin(p) | Points::Mcap { file: p, .. } => p,
        }
    }
}

/// How to open a ROOT.
#[derive(Clone, Debug, Default)]
pub struct OpenOptions {
    /// the dataset kind; None: detected from the layout ([`detect`])
    pub kind: Option<Kind>,
    /// KITTI label folder (default `labels`, `scribbles` for ScribbleKITTI)
    pub label_dir: Option<String>,
    /// nuScenes version folder (default: the first of v1.0-trainval, v1.0-mini, v1.0-test)
    pub version: Option<String>,
    /// MCAP topics (default: every PointCloud2 topic)
    pub topics: Vec<String>,
    /// a `semantic-kitti.yaml`-style label configuration replacing the built-in map
    pub label_config: Option<PathBuf>,
    /// the largest MCAP record (message, chunk) read while listing; None:
    /// [`mcap::DEFAULT_MAX_RECORD_BYTES`]
    pub max_record_bytes: Option<u64>,
    /// follow symbolic links that lead out of a nuScenes dataroot (refused by default: a crafted
    /// dataset could read any file of the machine into the outputs)
    pub follow_symlinks: bool,
}

/// How to load a scan.
#[derive(Clone, Copy, Debug, Default)]
pub struct LoadOptions {
    /// drop points with non-finite values instead of failing
    pub drop_invalid: bool,
    /// the largest MCAP record read, and decoded scan, while loading; None:
    /// [`mcap::DEFAULT_MAX_RECORD_BYTES`]
    pub max_record_bytes: Option<u64>,
}

/// A loaded scan and what was dropped on the way.
#[derive(Clone, Debug)]
pub struct Loaded {
    /// the points, with their labels where the scan has a label file
    pub scan: Scan,
    /// points dropped for non-finite values (only with `drop_invalid`)
    pub dropped: usize,
    /// NaN points of non-dense PointCloud2 clouds, skipped as the format intends
    pub skipped_nan: usize,
    /// returns at the origin (x = y = z = 0, a sensor's no-return points), dropped
    pub origin: usize,
    /// where points were dropped (non-finite or at the origin): the index in the file's points
    /// of each point of `scan`, and the file's point count; None: `scan` holds every point
    pub kept: Option<(Vec<u32>, usize)>,
}

/// A dataset opened and listed: its scans, in a stable order, and its label map.
#[derive(Clone, Debug)]
pub struct Dataset {
    /// what the root holds (given or detected)
    pub kind: Kind,
    /// whose defaults apply: `kind`'s own, or for a mix output those of the dataset it was mixed
    /// from, as its `mix.jsonl` records them ([`crate::input::formats::mix_record::source`])
    pub source: Source,
    /// the ROOT opened: a folder or a single point file
    pub root: PathBuf,
    /// every scan listed, in a stable order (sequences, scenes and recordings sorted by name)
    pub scans: Vec<ScanRef>,
    /// the map labels are checked against (built in, the root's `lasermix-labels.yaml`, or
    /// [`OpenOptions::label_config`])
    pub label_map: LabelMap,
    /// things found wrong while listing (reported by `info`)
    pub problems: Vec<String>,
    /// source files that could not be listed at all (their scans are missing; the commands exit
    /// 1 at the end), each with its error
    pub failed: Vec<Reported>,
    /// source files listed only in part (a truncated recording: the messages before the damage),
    /// each with its error; every command reports them as failed (exit 1) and reads the rest
    pub warnings: Vec<String>,
    /// recordings damaged only past the end of their data section (their summary cut off), each
    /// with its error: every scan is listed and read, so every command warns of them and none
    /// fails for them
    pub summary_damage: Vec<String>,
}

fn not_dataset(path: &Path, why: impl Into<String>) -> Error {
    Error::NotADataset {
        path: path.to_path_buf(),
        why: why.into(),
    }
}

fn sorted_entries(dir: &Path) -> Result<Vec<PathBuf>> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .map_err(|e| Error::io(dir, e))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .collect();
    v.sort();
    Ok(v)
}

fn file_name(p: &Path) -> String {
    p.file_name()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default()
}

impl Dataset {
    /// Whether any scan is in a standard subset (train, val or test). Recordings, single files
    /// and unknown sequences or scenes are in none, so a subset's default falls back to all.
    pub fn has_standard_subsets(&self) -> bool {
        self.scans.iter().any(|s| s.subset != Subset::Other)
    }

    /// Detects and lists the dataset at `root`.
    pub fn open(root: &Path, opts: &OpenOptions) -> Result<Dataset> {
        if !root.exists() {
            return Err(Error::io(
                root,
                std::io::Error::new(std::io::ErrorKind::NotFound, "no such file or directory"),
            ));
        }
        let kind = match opts.kind {
            Some(k) => k,
            None => detect(root)?,
        };
        let mut ds = match kind {
            Kind::SemanticKitti | Kind::ScribbleKitti => open_kitti(root, kind, opts)?,
            Kind::NuScenes => open_nuscenes(root, opts)?,
            Kind::Mcap => open_mcap(root, opts)?,
        };
        if let Some(cfg) = &opts.label_config {
            ds.label_map = LabelMap::from_yaml(cfg)?;
        }
        if matches!(kind, Kind::SemanticKitti | Kind::ScribbleKitti) && root.is_dir() {
            if let Some(o) = crate::input::formats::mix_record::source(root)? {
                ds.source = o;
            }
        }
        ds.check_unique_ids()?;
        Ok(ds)
    }

    /// Loads one scan: points, labels (count and ids checked), the non-finite policy, and the
    /// returns at the origin dropped ([`Loaded::origin`]).
    pub fn load(&self, r: &ScanRef, opts: LoadOptions) -> Result<Loaded> {
        let (mut scan, skipped_nan) = match &r.points {
            Points::KittiBin(p) => (kitti::read_bin(p)?, 0),
            Points::PcdBin(p) => (nuscenes::read_pcd_bin(p)?, 0),
            Points::Mcap {
                file,
                topic,
                index,
                at,
            } => {
                let d =
                    mcap::read_message(file, topic, *index, at.as_ref(), opts.max_record_bytes)?;
                // named by its index in the message, not among the points kept
                if let (Some(bad), false) = (d.non_finite_intensity, opts.drop_invalid) {
                    return Err(mcap::non_finite_intensity(file, topic, *index, bad));
                }
                (d.scan, d.skipped)
            }
        };
        if let Some(rp) = &r.ring {
            scan.ring = Some(kitti::read_ring(rp, scan.len())?);
        }
        if let Some(lp) = &r.labels {
            let labels = match self.kind {
                Kind::NuScenes => nuscenes::read_lidarseg(lp, scan.len())?,
                _ => kitti::read_label(lp, scan.len())?,
            };
            self.label_map.check(&labels, lp)?;
            scan.labels = Some(labels);
        }
        let (mut dropped, mut kept, total) = (0, None, scan.len());
        if let Some((i, field)) = scan.first_non_finite() {
            if !opts.drop_invalid {
                return Err(Error::NonFinite {
                    path: r.points_path().to_path_buf(),
                    index: i,
                    field,
                });
            }
            dropped = scan.drop_tracked(Scan::finite_mask, &mut kept);
        }
        // every command projects or mixes what is loaded here: a point at the origin has no
        // direction, so it is dropped (and counted) once, before anything sees it
        let origin = scan.drop_tracked(Scan::off_origin_mask, &mut kept);
        Ok(Loaded {
            scan,
            dropped,
            skipped_nan,
            origin,
            kept: kept.map(|k| (k, total)),
        })
    }

    /// Scan ids name outputs and cache folders: two scans with one id (a crafted table, or MCAP
    /// recordings whose names and topics run together) would overwrite each other.
    fn check_unique_ids(&self) -> Result<()> {
        let mut seen: HashMap<&str, &ScanRef> = HashMap::with_capacity(self.scans.len());
        for s in &self.scans {
            if let Some(first) = seen.insert(s.id.as_str(), s) {
                return Err(Error::invalid(
                    s.points_path(),
                    format!(
                        "two scans have the id {:?} (the other is in {}); ids must be unique",
                        crate::input::paths::printable(&s.id, false),
                        first.points_path().display()
                    ),
                ));
            }
        }
        Ok(())
    }

    /// Scans of one standard subset (`None`: all).
    pub fn subset(&self, subset: Option<Subset>) -> Vec<&ScanRef> {
        self.scans
            .iter()
            .filter(|s| subset.is_none_or(|w| s.subset == w))
            .collect()
    }

    /// Looks scans up by id.
    pub fn index_by_id(&self) -> HashMap<&str, usize> {
        self.scans
            .iter()
            .enumerate()
            .map(|(i, s)| (s.id.as_str(), i))
            .collect()
    }
}

/// Guesses the dataset kind from the layout.
pub fn detect(root: &Path) -> Result<Kind> {
    let name = file_name(root);
    if root.is_file() {
        return if name.ends_with(".mcap") {
            Ok(Kind::Mcap)
        } else if name.ends_with(".pcd.bin") {
            Ok(Kind::NuScenes)
        } else if name.ends_with(".bin") {
            Ok(Kind::SemanticKitti)
        } else {
            Err(not_dataset(
                root,
                "a single file must be a KITTI .bin, a nuScenes .pcd.bin or an .mcap",
            ))
        };
    }
    if root.join("sequences").is_dir() {
        let seqs = sorted_entries(&root.join("sequences"))?;
        let scribbles = seqs.iter().any(|s| s.join("scribbles").is_dir());
        let labels = seqs.iter().any(|s| s.join("labels").is_dir());
        return Ok(if scribbles && !labels {
            Kind::ScribbleKitti
        } else {
            Kind::SemanticKitti
        });
    }
    if root.join("samples").join("LIDAR_TOP").is_dir() || version_dir(root, None).is_some() {
        return Ok(Kind::NuScenes);
    }
    if root.is_dir()
        && sorted_entries(root)?
            .iter()
            .any(|p| file_name(p).ends_with(".mcap"))
    {
        return Ok(Kind::Mcap);
    }
    Err(not_dataset(
        root,
        "found neither sequences/ (SemanticKITTI), samples/LIDAR_TOP or v1.0-*/ (nuScenes), nor .mcap files",
    ))
}

fn open_kitti(root: &Path, kind: Kind, opts: &OpenOptions) -> Result<Dataset> {
    let own = root.join(crate::input::labels::OWN_CONFIG);
    let label_map = if root.is_dir() && own.exists() {
        LabelMap::from_yaml(&own)?
    } else {
        LabelMap::semantickitti()
    };
    let mut problems = Vec::new();
    let mut scans = Vec::new();
    if root.is_file() {
        let id = root
            .file_stem()
            .map_or("scan".into(), |s| s.to_string_lossy().into_owned());
        let label = root
            .parent()
            .and_then(Path::parent)
            .map(|seq| seq.join("labels").join(format!("{id}.label")))
            .filter(|p| p.is_file());
        let ring = root
            .parent()
            .and_then(Path::parent)
            .map(|seq| seq.join(RING_DIR).join(format!("{id}.ring")))
            .filter(|p| std::fs::symlink_metadata(p).is_ok());
        scans.push(ScanRef {
            id,
            sequence: String::new(),
            frame: 0,
            points: Points::KittiBin(root.to_path_buf()),
            labels: label,
            ring,
            sample_token: None,
            log_time: None,
            subset: Subset::Other,
        });
        return Ok(Dataset {
            kind,
            source: Source::of(kind),
            root: root.into(),
            scans,
            label_map,
            problems,
            failed: Vec::new(),
            warnings: Vec::new(),
            summary_damage: Vec::new(),
        });
    }
    let label_dir = opts.label_dir.clone().unwrap_or_else(|| {
        if kind == Kind::ScribbleKitti {
            "scribbles".into()
        } else {
            "labels".into()
        }
    });
    let seq_root = root.join("sequences");
    if !seq_root.is_dir() {
        return Err(not_dataset(root, "no sequences/ folder"));
    }
    if let Some(given) = &opts.label_dir {
        check_label_dir(&seq_root, given)?;
    }
    for seq_dir in sorted_entries(&seq_root)? {
        if !seq_dir.is_dir() {
            continue;
        }
        let seq = file_name(&seq_dir);
        let velo = seq_dir.join("velodyne");
        if !velo.is_dir() {
            problems.push(format!("sequence {seq} has no velodyne/ folder"));
            continue;
        }
        let mut frame = 0;
        let mut unlabeled = 0;
        for bin in sorted_entries(&velo)? {
            if !file_name(&bin).ends_with(".bin") {
                continue;
            }
            let stem = bin
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_default();
            let label = seq_dir.join(&label_dir).join(format!("{stem}.label"));
            // whatever stands there is the label file: a FIFO or a folder fails the scan by name
            // when it is read, instead of making the scan silently unlabeled
            let labels = std::fs::symlink_metadata(&label).is_ok().then_some(label);
            unlabeled += labels.is_none() as usize;
            let ring = seq_dir.join(RING_DIR).join(format!("{stem}.ring"));
            let ring = std::fs::symlink_metadata(&ring).is_ok().then_some(ring);
            scans.push(ScanRef {
                id: format!("{seq}/{stem}"),
                sequence: seq.clone(),
                frame,
                points: Points::KittiBin(bin),
                labels,
                ring,
                sample_token: None,
                log_time: None,
                subset: subsets::kitti_subset(&seq),
            });
            frame += 1;
        }
        if unlabeled > 0 && subsets::kitti_subset(&seq) != Subset::Test {
            problems.push(format!(
                "sequence {seq}: {unlabeled} scans without {label_dir}/ files"
            ));
        }
    }
    if scans.is_empty() {
        return Err(not_dataset(
            root,
            "sequences/ holds no velodyne/*.bin scans",
        ));
    }
    Ok(Dataset {
        kind,
        source: Source::of(kind),
        root: root.into(),
        scans,
        label_map,
        problems,
        failed: Vec::new(),
        warnings: Vec::new(),
        summary_damage: Vec::new(),
    })
}

/// A `--label-dir` that no sequence has is a mistake (a typo would convert everything unlabeled):
/// it is refused, naming the folders the sequences do have.
fn check_label_dir(seq_root: &Path, given: &str) -> Result<()> {
    let seqs: Vec<PathBuf> = sorted_entries(seq_root)?
        .into_iter()
        .filter(|p| p.is_dir())
        .collect();
    if seqs.iter().any(|s| s.join(given).is_dir()) {
        return Ok(());
    }
    let mut found: Vec<String> = seqs
        .iter()
        .flat_map(|s| sorted_entries(s).unwrap_or_default())
        .filter(|p| p.is_dir() && file_name(p) != "velodyne")
        .map(|p| file_name(&p))
        .collect();
    found.sort();
    found.dedup();
    Err(not_dataset(
        seq_root,
        format!(
            "label folder {:?}: no sequence has a {}/ folder (label folders found: {})",
            crate::input::paths::printable(given, false),
            crate::input::paths::printable(given, false),
            if found.is_empty() {
                "none".into()
            } else {
                found.join(", ")
            }
        ),
    ))
}

/// Refuses a table whose records give one value of `field` twice, naming the table, the field
/// and the value.
fn unique<'a>(table: &Path, field: &str, values: impl Iterator<Item = &'a str>) -> Result<()> {
    let mut seen = std::collections::HashSet::new();
    for v in values {
        if !seen.insert(v) {
            return Err(Error::invalid(
                table,
                format!(
                    "two records have the {field} {:?}; each must be unique",
                    crate::input::paths::printable(v, false)
                ),
            ));
        }
    }
    Ok(())
}

fn version_dir(root: &Path, version: Option<&str>) -> Option<PathBuf> {
    let candidates: Vec<&str> = match version {
        Some(v) => vec![v],
        None => vec!["v1.0-trainval", "v1.0-mini", "v1.0-test"],
    };
    candidates
        .into_iter()
        .map(|v| root.join(v))
        .find(|d| d.join("sample_data.json").is_file())
}

fn open_nuscenes(root: &Path, opts: &OpenOptions) -> Result<Dataset> {
    let label_map = LabelMap::nuscenes();
    let mut problems = Vec::new();
    let listed = |scans, label_map, problems| Dataset {
        kind: Kind::NuScenes,
        source: Source::of(Kind::NuScenes),
        root: root.into(),
        scans,
        label_map,
        problems,
        failed: Vec::new(),
        warnings: Vec::new(),
        summary_damage: Vec::new(),
    };
    let plain = |p: PathBuf| {
        let id = file_name(&p).trim_end_matches(".pcd.bin").to_string();
        ScanRef {
            id,
            sequence: String::new(),
            frame: 0,
            points: Points::PcdBin(p),
            labels: None,
            ring: None,
            sample_token: None,
            log_time: None,
            subset: Subset::Other,
        }
    };
    if root.is_file() {
        return Ok(listed(vec![plain(root.to_path_buf())], label_map, problems));
    }
    if let Some(v) = &opts.version {
        if version_dir(root, Some(v)).is_none() {
            let found: Vec<String> = ["v1.0-trainval", "v1.0-mini", "v1.0-test"]
                .iter()
                .filter(|d| root.join(d).join("sample_data.json").is_file())
                .map(|d| d.to_string())
                .collect();
            return Err(not_dataset(
                root,
                format!(
                    "nuScenes version {:?}: no {}/sample_data.json here (found: {})",
                    crate::input::paths::printable(v, false),
                    crate::input::paths::printable(v, false),
                    if found.is_empty() {
                        "none".into()
                    } else {
                        found.join(", ")
                    }
                ),
            ));
        }
    }
    let Some(vdir) = version_dir(root, opts.version.as_deref()) else {
        let dir = root.join("samples").join("LIDAR_TOP");
        if !dir.is_dir() {
            return Err(not_dataset(
                root,
                "no v1.0-*/sample_data.json and no samples/LIDAR_TOP/",
            ));
        }
        problems.push("no v1.0-*/ tables: scans listed from samples/LIDAR_TOP without tokens, scenes or labels".into());
        let scans: Vec<ScanRef> = sorted_entries(&dir)?
            .into_iter()
            .filter(|p| file_name(p).ends_with(".pcd.bin"))
            .map(plain)
            .collect();
        return Ok(listed(scans, label_map, problems));
    };
    let mini = file_name(&vdir).contains("mini");
    let scenes: Vec<nuscenes::SceneRec> = nuscenes::read_table(&vdir, "scene")?;
    let samples: Vec<nuscenes::SampleRec> = nuscenes::read_table(&vdir, "sample")?;
    let sample_data: Vec<nuscenes::SampleDataRec> = nuscenes::read_table(&vdir, "sample_data")?;
    let lidarseg: Vec<nuscenes::LidarsegRec> = if vdir.join("lidarseg.json").is_file() {
        nuscenes::read_table(&vdir, "lidarseg")?
    } else {
        Vec::new()
    };
    // every token used as an id, a key or (through the cache) a folder name is checked at the source
    let [scene_json, sample_json, sample_data_json, lidarseg_json] =
        ["scene", "sample", "sample_data", "lidarseg"].map(|t| nuscenes::table_path(&vdir, t));
    let token = nuscenes::check_token;
    for s in &scenes {
        token(&scene_json, "token", &s.token, false)?;
        token(
            &scene_json,
            "first_sample_token",
            &s.first_sample_token,
            true,
        )?;
    }
    for s in &samples {
        token(&sample_json, "token", &s.token, false)?;
        token(&sample_json, "scene_token", &s.scene_token, false)?;
        token(&sample_json, "next", &s.next, true)?;
    }
    for sd in &sample_data {
        token(&sample_data_json, "token", &sd.token, false)?;
        token(&sample_data_json, "sample_token", &sd.sample_token, false)?;
        // every record's file, key frame or sweep, camera or LiDAR: one that leaves the dataroot
        // would otherwise just not be found as a LIDAR_TOP key frame
        crate::input::formats::check_relative(
            &sample_data_json,
            &sd.token,
            "filename",
            &sd.filename,
        )?;
    }
    for l in &lidarseg {
        token(
            &lidarseg_json,
            "sample_data_token",
            &l.sample_data_token,
            false,
        )?;
    }
    // a token (or scene name) twice would let the later record silently replace the earlier
    unique(
        &scene_json,
        "token",
        scenes.iter().map(|s| s.token.as_str()),
    )?;
    unique(&scene_json, "name", scenes.iter().map(|s| s.name.as_str()))?;
    unique(
        &sample_json,
        "token",
        samples.iter().map(|s| s.token.as_str()),
    )?;
    unique(
        &sample_data_json,
        "token",
        sample_data.iter().map(|s| s.token.as_str()),
    )?;
    unique(
        &sample_data_json,
        "sample_token of a LIDAR_TOP key frame",
        sample_data
            .iter()
            .filter(|sd| sd.is_key_frame && sd.filename.starts_with("samples/LIDAR_TOP/"))
            .map(|s| s.sample_token.as_str()),
    )?;
    unique(
        &lidarseg_json,
        "sample_data_token",
        lidarseg.iter().map(|l| l.sample_data_token.as_str()),
    )?;
    let mut inside = crate::input::formats::InsideRoot::new(root, opts.follow_symlinks)?;
    let sample_by_token: HashMap<&str, &nuscenes::SampleRec> =
        samples.iter().map(|s| (s.token.as_str(), s)).collect();
    let lidar_by_sample: HashMap<&str, &nuscenes::SampleDataRec> = sample_data
        .iter()
        .filter(|sd| sd.is_key_frame && sd.filename.starts_with("samples/LIDAR_TOP/"))
        .map(|sd| (sd.sample_token.as_str(), sd))
        .collect();
    let seg_by_sd: HashMap<&str, &nuscenes::LidarsegRec> = lidarseg
        .iter()
        .map(|l| (l.sample_data_token.as_str(), l))
        .collect();
    let mut scans = Vec::new();
    let mut scenes_sorted: Vec<&nuscenes::SceneRec> = scenes.iter().collect();
    scenes_sorted.sort_by(|a, b| a.name.cmp(&b.name));
    // a sample belongs to one scene: each is visited at most once over all scenes' chains
    let mut scene_of: HashMap<&str, &str> = HashMap::new();
    for scene in scenes_sorted {
        let subset = subsets::nuscenes_subset(&scene.name, mini);
        let mut token = scene.first_sample_token.as_str();
        let mut frame = 0;
        while !token.is_empty() {
            let chain_error = |why: String| {
                Error::invalid(
                    &sample_json,
                    format!("scene {} (token {}): {why}", scene.name, scene.token),
                )
            };
            // a broken chain would silently drop the rest of the scene: refused as the loop is
            let Some(sample) = sample_by_token.get(token) else {
                return Err(chain_error(format!(
                    "the sample chain reaches sample {token}, which is not in sample.json"
                )));
            };
            if let Some(other) = scene_of.insert(token, &scene.name) {
                return Err(chain_error(if other == scene.name {
                    format!("the sample chain loops (sample {token} comes twice)")
                } else {
                    format!("the sample chain reaches sample {token}, already in scene {other}")
                }));
            }
            if sample.scene_token != scene.token {
                return Err(chain_error(format!(
                    "the sample chain reaches sample {token}, whose scene_token is {}",
                    sample.scene_token
                )));
            }
            match lidar_by_sample.get(token) {
                Some(sd) => {
                    let points =
                        inside.resolve(&sample_data_json, &sd.token, "filename", &sd.filename)?;
                    let labels = match seg_by_sd.get(sd.token.as_str()) {
                        Some(l) => Some(inside.resolve(
                            &lidarseg_json,
                            &l.token,
                            "filename",
                            &l.filename,
                        )?),
                        None => None,
                    };
                    if let Some(l) = &labels {
                        if !l.is_file() {
                            problems.push(format!("lidarseg file {} is missing", l.display()));
                        }
                    }
                    scans.push(ScanRef {
                        id: sd.token.clone(),
                        sequence: scene.name.clone(),
                        frame,
                        points: Points::PcdBin(points),
                        labels: labels.filter(|l| l.is_file()),
                        ring: None,
                        sample_token: Some(sample.token.clone()),
                        log_time: Some(sd.timestamp.max(0) as u64 * 1000),
                        subset,
                    });
                    frame += 1;
                }
                None => problems.push(format!("sample {token} has no LIDAR_TOP key frame")),
            }
            token = sample.next.as_str();
        }
    }
    Ok(listed(scans, label_map, problems))
}

fn open_mcap(root: &Path, opts: &OpenOptions) -> Result<Dataset> {
    let files: Vec<PathBuf> = if root.is_file() {
        vec![root.to_path_buf()]
    } else {
        sorted_entries(root)?
            .into_iter()
            .filter(|p| file_name(p).ends_with(".mcap"))
            .collect()
    };
    if files.is_empty() {
        return Err(not_dataset(
            root,
            "no .mcap files here (MCAP recordings were asked for)",
        ));
    }
    let many = files.len() > 1;
    let mut scans = Vec::new();
    let mut problems = Vec::new();
    let mut failed = Vec::new();
    let mut warnings = Vec::new();
    let mut summary_damage = Vec::new();
    let mut first_error = None;
    // every PointCloud2 topic is listed, so that a --topic matching none can name those there are
    let mut topics_found: BTreeMap<String, usize> = BTreeMap::new();
    let mut listed_files = 0;
    for file in &files {
        let (mut msgs, err) = mcap::list_partial(file, &[], opts.max_record_bytes);
        if let Some(e) = err.as_ref().filter(|e| e.loses_no_message()) {
            summary_damage.push(e.to_string());
        } else if let Some(e) = err {
            if msgs.is_empty() {
                // this file fails; the others are listed
                failed.push(Reported::from(&e));
                problems.push(e.to_string());
                first_error.get_or_insert(e);
                continue;
            }
            let w = format!(
                "{e}; listed the {} complete PointCloud2 message{} before the damage",
                msgs.len(),
                if msgs.len() == 1 { "" } else { "s" }
            );
            problems.push(w.clone());
            warnings.push(w);
        }
        listed_files += 1;
        for m in &msgs {
            *topics_found.entry(m.topic.clone()).or_default() += 1;
        }
        if !opts.topics.is_empty() {
            msgs.retain(|m| opts.topics.contains(&m.topic));
        }
        if msgs.is_empty() {
            problems.push(format!(
                "{}: no PointCloud2 messages on the chosen topics",
                file.display()
            ));
        }
        let stem = file_name(file).trim_end_matches(".mcap").to_string();
        for m in msgs {
            let id = if many {
                format!("{stem}{}/{}", m.topic, m.index)
            } else {
                format!("{}/{}", m.topic, m.index)
            };
            scans.push(ScanRef {
                id,
                sequence: if many {
                    format!("{stem}{}", m.topic)
                } else {
                    m.topic.clone()
                },
                frame: m.index,
                points: Points::Mcap {
                    file: file.clone(),
                    topic: m.topic,
                    index: m.index,
                    at: m.at,
                },
                labels: None,
                ring: None,
                sample_token: None,
                log_time: Some(m.log_time),
                subset: Subset::Other,
            });
        }
    }
    if listed_files == 0 {
        if let Some(e) = first_error {
            if failed.len() < 2 {
                return Err(e);
            }
            // every recording failed: each is named, not the first alone
            const NAMED: usize = 10;
            let mut each: Vec<&str> = failed
                .iter()
                .take(NAMED)
                .map(|r| r.message.as_str())
                .collect();
            let more = format!("and {} more", failed.len().saturating_sub(NAMED));
            if failed.len() > NAMED {
                each.push(&more);
            }
            let message = format!(
                "none of its {} recordings could be read: {}",
                failed.len(),
                each.join("; ")
            );
            return Err(match e.advice() {
                Some(a) => Error::advised(root, message, a),
                None => Error::invalid(root, message),
            });
        }
    }
    let missing: Vec<String> = opts
        .topics
        .iter()
        .filter(|t| !topics_found.contains_key(*t))
        .map(|t| format!("{:?}", crate::input::paths::printable(t, false)))
        .collect();
    if !missing.is_empty() && failed.is_empty() {
        return Err(not_dataset(
            root,
            format!(
                "topic {}: no PointCloud2 messages on it (PointCloud2 topics found: {})",
                missing.join(", "),
                if topics_found.is_empty() {
                    "none".into()
                } else {
                    topics_found
                        .keys()
                        .map(|t| crate::input::paths::printable(t, false))
                        .collect::<Vec<_>>()
                        .join(", ")
                }
            ),
        ));
    }
    Ok(Dataset {
        kind: Kind::Mcap,
        source: Source::of(Kind::Mcap),
        root: root.into(),
        scans,
        label_map: LabelMap::semantickitti(),
        problems,
        failed,
        warnings,
        summary_damage,
    })
}
