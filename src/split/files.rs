//! Split files: lists in lasermix ids, LaserMix's own list format, or mmdet3d info pickles, plus
//! `split.json`; `check` verifies a split directory (`import`, in [`super::import`], rewrites
//! existing lists).

use super::pickle::{self, Infos, PyInt};
use super::{Ratio, Split, Track};
use crate::core::error::{Advice, Error, Result};
use crate::core::kind::Kind;
use crate::input::dataset::{Dataset, ScanRef};
use crate::input::lists;
use serde::{Deserialize, Serialize};
use sha2::Digest;
use std::collections::{BTreeMap, HashSet};
use std::path::{Path, PathBuf};

/// The file format of split lists.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Format {
    /// one lasermix scan id per line
    Ids,
    /// LaserMix's lists: KITTI velodyne paths, nuScenes sample tokens
    Lasermix,
    /// mmdet3d info pickles (what the current LaserMix code loads)
    Mmdet3d,
}

/// The SHA-256 of `bytes`, as 64 lowercase hex digits.
pub fn sha256_hex(bytes: &[u8]) -> String {
    sha2::Sha256::digest(bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

/// One scan as a line of `format`.
pub fn line(ds: &Dataset, r: &ScanRef, format: Format) -> Result<String> {
    match (format, ds.kind) {
        (Format::Lasermix, Kind::SemanticKitti | Kind::ScribbleKitti) => {
            let frame = r.id.rsplit('/').next().unwrap_or_default();
            Ok(format!(
                "/data_odometry_velodyne/dataset/sequences/train/{}/velodyne/{frame}.bin",
                r.sequence
            ))
        }
        (Format::Lasermix, Kind::NuScenes) => sample_token(r),
        (Format::Lasermix, Kind::Mcap) => Err(Error::Unsupported {
            what: "LaserMix lists",
            dataset: ds.kind,
            supported: "SemanticKITTI, ScribbleKITTI and nuScenes",
        }),
        _ => Ok(r.id.clone()),
    }
}

/// The sample token of a nuScenes scan, by which LaserMix's lists and mmdet3d's infos name it;
/// a dataroot without its tables has none, and such a list could not be read back.
fn sample_token(r: &ScanRef) -> Result<String> {
    r.sample_token.clone().ok_or_else(|| {
        Error::invalid(
            r.points_path(),
            "a nuScenes scan without a sample token (no tables?)",
        )
    })
}

fn rel(ds: &Dataset, p: &Path) -> String {
    p.strip_prefix(&ds.root).unwrap_or(p).display().to_string()
}

/// One nuScenes `data_list` entry.
fn nuscenes_entry(ds: &Dataset, i: usize) -> Result<pickle::NuScenesEntry> {
    let r = &ds.scans[i];
    Ok(pickle::NuScenesEntry {
        sample_idx: PyInt(i as i64),
        token: sample_token(r)?,
        timestamp: r.log_time.unwrap_or(0) as f64 / 1e9,
        lidar_points: pickle::NuScenesPoints {
            num_pts_feats: PyInt(5),
            lidar_path: file_name(r.points_path()),
        },
        pts_semantic_mask_path: r.labels.as_ref().map(|l| rel(ds, l)),
    })
}

/// One SemanticKITTI or ScribbleKITTI `data_list` entry.
fn kitti_entry(ds: &Dataset, i: usize) -> pickle::KittiEntry {
    let r = &ds.scans[i];
    let frame = r.id.rsplit('/').next().unwrap_or_default();
    let label_dir = if ds.kind == Kind::ScribbleKitti {
        "scribbles"
    } else {
        "labels"
    };
    let mask = r.labels.as_ref().map_or(
        format!("sequences/{}/{label_dir}/{frame}.label", r.sequence),
        |l| rel(ds, l),
    );
    let num = |s: &str| s.parse::<u64>().map_or(s.to_string(), |v| v.to_string());
    pickle::KittiEntry {
        lidar_points: pickle::KittiPoints {
            lidar_path: rel(ds, r.points_path()),
            num_pts_feats: PyInt(4),
        },
        pts_semantic_mask_path: mask,
        sample_id: format!("{}{}", num(&r.sequence), num(frame)),
    }
}

/// The bytes of an mmdet3d info pickle over scans `idx`: mmdet3d's SemanticKITTI and nuScenes
/// datasets read them; MCAP recordings have no mmdet3d dataset (its `lidar_path` would name a
/// whole recording), and are refused as for LaserMix's lists.
pub fn mmdet3d_pickle(ds: &Dataset, idx: &[usize]) -> Result<Vec<u8>> {
    Ok(match ds.kind {
        Kind::Mcap => {
            return Err(Error::Unsupported {
                what: "mmdet3d info pickles",
                dataset: ds.kind,
                supported: "SemanticKITTI, ScribbleKITTI and nuScenes",
            })
        }
        Kind::NuScenes => pickle::dumps(&Infos {
            metainfo: pickle::NuScenesMeta {
                dataset: "nuscenes",
                version: "v1.0-trainval",
                info_version: "1.1",
            },
            data_list: idx
                .iter()
                .map(|&i| nuscenes_entry(ds, i))
                .collect::<Result<Vec<_>>>()?,
        }),
        kind => pickle::dumps(&Infos {
            metainfo: pickle::KittiMeta {
                dataset: if kind == Kind::ScribbleKitti {
                    "ScribbleKITTI"
                } else {
                    "SemanticKITTI"
                },
            },
            data_list: idx.iter().map(|&i| kitti_entry(ds, i)).collect(),
        }),
    })
}

/// The scans a list file of a split folder names (`entries_of`): a regular file, as every file of
/// a folder lasermix reads must be.
pub fn read_any(path: &Path) -> Result<Vec<lists::Entry>> {
    entries_of(
        crate::input::formats::read_regular(path, lists::MAX_LIST_BYTES, "a list")?,
        path,
    )
}

/// The scans a list given on the command line names (`--list`, `--labeled`, `--unlabeled`): a
/// list in any text format or an mmdet3d info pickle, from a file, a pipe or standard input
/// ([`lists::read_bytes`]).
pub fn read_given(path: &Path) -> Result<Vec<lists::Entry>> {
    entries_of(lists::read_bytes(path)?, path)
}

/// The scans a list names or, when it holds a pickle, an mmdet3d info pickle: nuScenes entries by
/// their sample token, others by their `lidar_path` (read like a list line).
fn entries_of(bytes: Vec<u8>, path: &Path) -> Result<Vec<lists::Entry>> {
    if !pickle::is_pickle(&bytes) {
        return Ok(lists::parse(&lists::text_of(bytes, path)?));
    }
    let entries = pickle::loads(&bytes).map_err(|m| Error::invalid(path, m))?;
    Ok(entries
        .into_iter()
        .map(|e| match e.token {
            Some(t) if t.len() == 32 && t.bytes().all(|b| b.is_ascii_hexdigit()) => {
                lists::Entry::Token(t.to_ascii_lowercase())
            }
            _ => lists::parse_line(&e.lidar_points.lidar_path),
        })
        .collect())
}

/// The file names of one ratio's labeled and unlabeled lists.
pub fn file_names(dataset: &str, ratio: &Ratio, format: Format) -> (String, String) {
    let p = ratio.label();
    match format {
        Format::Mmdet3d => (
            format!("{dataset}_infos_train.{p}.pkl"),
            format!("{dataset}_infos_train.{p}-unlabeled.pkl"),
        ),
        _ => (
            format!("{dataset}_{p}pct.txt"),
            format!("{dataset}_{p}pct_unlabeled.txt"),
        ),
    }
}

/// The bytes of a list of scans in `format`.
pub fn list_bytes(ds: &Dataset, idx: &[usize], format: Format) -> Result<Vec<u8>> {
    if format == Format::Mmdet3d {
        return mmdet3d_pickle(ds, idx);
    }
    let mut out = String::new();
    for &i in idx {
        out.push_str(&line(ds, &ds.scans[i], format)?);
        out.push('\n');
    }
    Ok(out.into_bytes())
}

/// One ratio's scan counts, as `split.json` records them.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct RatioCounts {
    /// scans in the labeled list
    pub labeled: usize,
    /// scans in the unlabeled list
    pub unlabeled: usize,
    /// labeled scans per sequence (sequence number, scene name or topic)
    pub labeled_per_sequence: BTreeMap<String, usize>,
}

/// `split.json`: how a split directory was made, and the sha256 of each list.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct SplitJson {
    /// the tool that wrote it: `lasermix <version>`
    pub tool: String,
    /// the dataset kind (`semantickitti`, …), also the prefix of the list file names
    pub dataset: String,
    /// the subset split: `train`, `val`, `test` or `all`
    pub subset: String,
    /// how the labeled scans were picked
    pub track: Track,
    /// the seed of the permutation (uniform) or of the block anchors (sequential)
    pub seed: u64,
    /// contiguous labeled blocks per sequence (sequential track only; None for uniform)
    pub blocks: Option<usize>,
    /// the format of the lists
    pub format: Format,
    /// the ratios in percent, as in file names (`10`, `0.5`)
    pub ratios: Vec<String>,
    /// the scans of the subset: the N of floor(N·p/100)
    pub scans_in_subset: usize,
    /// each ratio's counts, by ratio as in `ratios`
    pub counts: BTreeMap<String, RatioCounts>,
    /// file name -> sha256 of the list (lowercase hex)
    pub files: BTreeMap<String, String>,
}

/// Writes every ratio's lists and `split.json` into `out`.
#[allow(clippy::too_many_arguments)]
pub fn write(
    ds: &Dataset,
    splits: &[Split],
    out: &Path,
    format: Format,
    subset: &str,
    subset_len: usize,
    track: Track,
    seed: u64,
    blocks: Option<usize>,
) -> Result<SplitJson> {
    let mut files = BTreeMap::new();
    let mut counts = BTreeMap::new();
    for s in splits {
        let (lab, unl) = file_names(ds.kind.name(), &s.ratio, format);
        for (name, idx) in [(lab, &s.labeled), (unl, &s.unlabeled)] {
            let bytes = list_bytes(ds, idx, format)?;
            files.insert(name.clone(), sha256_hex(&bytes));
            crate::core::atomic::write(&out.join(&name), &bytes)?;
        }
        counts.insert(
            s.ratio.label(),
            RatioCounts {
                labeled: s.labeled.len(),
                unlabeled: s.unlabeled.len(),
                labeled_per_sequence: super::per_sequence(&ds.scans, &s.labeled),
            },
        );
    }
    let json = SplitJson {
        tool: format!("lasermix {}", env!("CARGO_PKG_VERSION")),
        dataset: ds.kind.name().into(),
        subset: subset.into(),
        track,
        seed,
        blocks,
        format,
        ratios: splits.iter().map(|s| s.ratio.label()).collect(),
        scans_in_subset: subset_len,
        counts,
        files,
    };
    let mut bytes =
        serde_json::to_vec_pretty(&json).map_err(|e| Error::invalid(out, e.to_string()))?;
    bytes.push(b'\n');
    crate::core::atomic::write(&out.join("split.json"), &bytes)?;
    Ok(json)
}

/// The report of `split check`.
#[derive(Clone, Debug, Serialize)]
pub struct CheckReport {
    /// true when no problem was found, here or in any ratio
    pub ok: bool,
    /// the subset checked against: the override, else split.json's, else
    /// [`super::default_subset`]'s
    pub subset: String,
    /// the scans of that subset
    pub scans_in_subset: usize,
    /// each ratio's check, in split.json's order (ascending without a split.json)
    pub ratios: Vec<RatioCheck>,
    /// problems of the directory as a whole: split.json's file names and checksums
    pub problems: Vec<String>,
}

/// One ratio's lists, as `split check` found them.
#[derive(Clone, Debug, Serialize)]
pub struct RatioCheck {
    /// the ratio in percent, as in file names (`10`, `0.5`)
    pub ratio: String,
    /// the labeled list's entries found in the dataset (duplicates counted)
    pub labeled: usize,
    /// the unlabeled list's entries found in the dataset (duplicates counted; 0 when it is missing)
    pub unlabeled: usize,
    /// floor(N·p/100) for the subset's N scans
    pub expected_labeled: usize,
    /// what is wrong with this ratio's lists
    pub problems: Vec<String>,
}

fn read_list(ds: &Dataset, path: &Path, problems: &mut Vec<String>) -> Result<Vec<usize>> {
    let entries = read_any(path)?;
    let resolved = lists::resolve(ds, &entries);
    if !resolved.missing.is_empty() {
        problems.push(format!(
            "{}: {} scans not in the dataset (first: {})",
            file_name(path),
            resolved.missing.len(),
            resolved.missing[0]
        ));
    }
    let mut seen = HashSet::new();
    let dups = resolved
        .indices
        .iter()
        .filter(|i| !seen.insert(**i))
        .count();
    if dups > 0 {
        problems.push(format!("{}: {dups} duplicate lines", file_name(path)));
    }
    Ok(resolved.indices)
}

/// `dir/name` for a file `name` that `split.json` (at `from`) names: a plain file name only
/// ([`crate::input::paths::is_plain`]), so that a crafted split.json cannot make `check` read elsewhere.
fn in_dir(from: &Path, dir: &Path, name: &str) -> Result<PathBuf> {
    if !crate::input::paths::is_plain(name) {
        return Err(Error::invalid(
            from,
            format!(
                "{:?} is not a plain file name of this directory",
                crate::input::paths::printable(name, false)
            ),
        ));
    }
    Ok(dir.join(name))
}

pub(super) fn file_name(p: &Path) -> String {
    p.file_name()
        .map_or(String::new(), |f| f.to_string_lossy().into_owned())
}

/// Verifies a split directory against `ds`: existence, duplicates, disjointness, coverage,
/// counts, nesting and checksums; `subset_override` (train, val, all) replaces split.json's subset.
pub fn check(ds: &Dataset, dir: &Path, subset_override: Option<&str>) -> Result<CheckReport> {
    let json_path = dir.join("split.json");
    let json: Option<SplitJson> = if json_path.is_file() {
        let b =
            crate::input::formats::read_regular(&json_path, lists::MAX_LIST_BYTES, "a split.json")?;
        Some(serde_json::from_slice(&b).map_err(|e| Error::Json {
            path: json_path.clone(),
            message: e.to_string(),
        })?)
    } else {
        None
    };
    let mut problems = Vec::new();
    let ratios: Vec<(Ratio, PathBuf, PathBuf)> = match &json {
        Some(j) => j
            .ratios
            .iter()
            .map(|r| {
                let ratio = Ratio::parse(r)?;
                let (a, b) = file_names(&j.dataset, &ratio, j.format);
                Ok((
                    ratio,
                    in_dir(&json_path, dir, &a)?,
                    in_dir(&json_path, dir, &b)?,
                ))
            })
            .collect::<Result<_>>()?,
        None => {
            let mut found = Vec::new();
            for e in std::fs::read_dir(dir)
                .map_err(|e| Error::io(dir, e))?
                .flatten()
            {
                let name = e.file_name().to_string_lossy().into_owned();
                // mmdet3d pickles: <dataset>_infos_train.<p>.pkl and …<p>-unlabeled.pkl
                if let Some(stem) = name.strip_suffix(".pkl") {
                    if let Some((prefix, p)) = stem.rsplit_once("_infos_train.") {
                        if let Ok(r) = Ratio::parse(p) {
                            found.push((
                                r,
                                e.path(),
                                dir.join(format!("{prefix}_infos_train.{p}-unlabeled.pkl")),
                            ));
                        }
                    }
                }
                // what `split import --format mmdet3d` writes: <name>_<p>pct.pkl, …pct-unlabeled.pkl
                if let Some(stem) = name.strip_suffix("pct.pkl") {
                    if let Some((prefix, p)) = stem.rsplit_once('_') {
                        if let Ok(r) = Ratio::parse(p) {
                            found.push((
                                r,
                                e.path(),
                                dir.join(format!("{prefix}_{p}pct-unlabeled.pkl")),
                            ));
                        }
                    }
                }
                if let Some(stem) = name.strip_suffix("pct.txt") {
                    if let Some((prefix, p)) = stem.rsplit_once('_') {
                        if let Ok(r) = Ratio::parse(p) {
                            found.push((
                                r,
                                e.path(),
                                dir.join(format!("{prefix}_{p}pct_unlabeled.txt")),
                            ));
                        }
                    }
                }
            }
            found.sort_by(|a, b| a.0.cmp(&b.0));
            found
        }
    };
    if ratios.is_empty() {
        return Err(Error::invalid(
            dir,
            "no split lists (<dataset>_<p>pct.txt or <dataset>_infos_train.<p>.pkl) found",
        ));
    }
    let subset_name = subset_override
        .map(str::to_string)
        .or_else(|| json.as_ref().map(|j| j.subset.clone()))
        .unwrap_or_else(|| super::default_subset(ds).map_or("all", |s| s.name()).into());
    // a subset check cannot guess: an unknown name (a typo, a hand-edited split.json) is refused
    let subset = match subset_name.as_str() {
        "all" => None,
        "train" => Some(crate::input::subsets::Subset::Train),
        "val" => Some(crate::input::subsets::Subset::Val),
        "test" => Some(crate::input::subsets::Subset::Test),
        other => {
            return Err(Error::advised(
                &json_path,
                format!(
                    "subset {:?} is not one of train, val, test, all",
                    crate::input::paths::printable(other, false)
                ),
                Advice::GiveSubset,
            ))
        }
    };
    let universe: HashSet<usize> = (0..ds.scans.len())
        .filter(|&i| super::covers(subset, ds.scans[i].subset))
        .collect();
    if let Some(j) = &json {
        for (name, sum) in &j.files {
            let Ok(path) = in_dir(&json_path, dir, name) else {
                let name = crate::input::paths::printable(name, false);
                problems.push(format!(
                    "split.json lists {name:?}, which is not a file name of this directory (not read)"
                ));
                continue;
            };
            if !path.exists() {
                problems.push(format!("{name}: listed in split.json but missing"));
                continue;
            }
            match crate::input::formats::read_regular(&path, lists::MAX_LIST_BYTES, "a list") {
                Ok(b) if sha256_hex(&b) == *sum => {}
                Ok(_) => problems.push(format!("{name}: sha256 differs from split.json")),
                Err(e) => problems.push(format!("{name}: {e}")),
            }
        }
    }
    let mut out = Vec::new();
    let mut previous: Option<(String, HashSet<usize>)> = None;
    for (ratio, lab_path, unl_path) in &ratios {
        let mut rp = Vec::new();
        let lab = read_list(ds, lab_path, &mut rp)?;
        let unl = if unl_path.is_file() {
            read_list(ds, unl_path, &mut rp)?
        } else {
            rp.push(format!("{} is missing", file_name(unl_path)));
            Vec::new()
        };
        let (ls, us): (HashSet<usize>, HashSet<usize>) =
            (lab.iter().copied().collect(), unl.iter().copied().collect());
        let both = ls.intersection(&us).count();
        if both > 0 {
            rp.push(format!("{both} scans are both labeled and unlabeled"));
        }
        let outside = ls.union(&us).filter(|i| !universe.contains(i)).count();
        if outside > 0 {
            rp.push(format!(
                "{outside} listed scans are outside the {subset_name} subset"
            ));
        }
        let uncovered = universe
            .iter()
            .filter(|i| !ls.contains(i) && !us.contains(i))
            .count();
        if uncovered > 0 {
            rp.push(format!(
                "{uncovered} scans of the {subset_name} subset are in neither list"
            ));
        }
        // split.json's counts are the lists'
        if let Some(c) = json.as_ref().and_then(|j| j.counts.get(&ratio.label())) {
            if (c.labeled, c.unlabeled) != (lab.len(), unl.len()) {
                rp.push(format!(
                    "split.json counts {} labeled and {} unlabeled scans, the lists hold {} and {}",
                    c.labeled,
                    c.unlabeled,
                    lab.len(),
                    unl.len()
                ));
            }
        }
        let expected = ratio.count(universe.len());
        if lab.len() != expected {
            rp.push(format!(
                "{} labeled scans, floor(N·p/100) = {expected}",
                lab.len()
            ));
        }
        if let Some((pr, prev)) = &previous {
            let lost = prev.iter().filter(|i| !ls.contains(i)).count();
            if lost > 0 {
                rp.push(format!(
                    "not nested: {lost} labeled scans of {pr}% are not labeled at {}%",
                    ratio.label()
                ));
            }
        }
        previous = Some((ratio.label(), ls));
        out.push(RatioCheck {
            ratio: ratio.label(),
            labeled: lab.len(),
            unlabeled: unl.len(),
            expected_labeled: expected,
            problems: rp,
        });
    }
    if let Some(j) = json.as_ref().filter(|j| {
        j.scans_in_subset != universe.len() && subset_override.is_none_or(|s| s == j.subset)
    }) {
        problems.push(format!(
            "split.json counts {} scans in the {} subset, the dataset has {}",
            j.scans_in_subset,
            subset_name,
            universe.len()
        ));
    }
    let ok = problems.is_empty() && out.iter().all(|r| r.problems.is_empty());
    Ok(CheckReport {
        ok,
        subset: subset_name,
        scans_in_subset: universe.len(),
        ratios: out,
        problems,
    })
}
