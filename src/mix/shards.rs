//! `mix --shard I/N`: the shards of one mix run share one output folder, on one host or many.
//! Pair k goes to shard k mod N ([`Shard::takes`]) and keeps its global number, so its outputs
//! (`2k`, `2k + 1`) never collide with another shard's. Each shard writes its `mix.jsonl` lines to
//! `mix.shard-I-of-N.jsonl` and a record `mix.shard-I-of-N.json` (the shard, the fingerprint of
//! the run's parameters, its failed pairs and the label counts of the label configuration's
//! `content`); the files every run writes once for the whole set — `mix.jsonl`,
//! `lasermix-labels.yaml` and, with `--cache`, `manifest.json` — are written by [`merge`] from the
//! shards' files, byte for byte those of one unsharded run.

use crate::core::error::{Advice, Error, Result};
use crate::output::cache::files;
use crate::output::shard::ShardRecord;
use crate::output::shard::{self, Shard};
use serde::{Deserialize, Serialize};
use sha2::Digest;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// A listed output's files in OUT: `sequences/00/velodyne/{id}.bin` of `points` points (16
/// bytes each) and `labels/{id}.label` (4 bytes each), regular files. A line naming an output whose
/// files are missing or cut short (deleted, or a shard's disk filled) is not merged.
fn check_output(
    out: &Path,
    s: Shard,
    output: usize,
    points: Option<u64>,
) -> std::result::Result<(), String> {
    let points = points.ok_or_else(|| format!("output {output:06} has no point count"))?;
    let seq = out.join("sequences").join("00");
    for (dir, ext, bytes) in [("velodyne", "bin", 16u64), ("labels", "label", 4)] {
        let path = seq.join(dir).join(format!("{output:06}.{ext}"));
        let size = match std::fs::symlink_metadata(&path) {
            Ok(m) if m.file_type().is_file() => m.len(),
            Ok(_) => return Err(format!("{} is not a regular file", path.display())),
            Err(_) => {
                return Err(format!(
                    "output {output:06} is listed, but {} is missing (shard {s} wrote it)",
                    path.display()
                ))
            }
        };
        if Some(size) != points.checked_mul(bytes) {
            return Err(format!(
                "{} holds {size} bytes, not the {points} points of its line (shard {s} wrote it)",
                path.display()
            ));
        }
    }
    Ok(())
}

/// The stem of a shard's files: `mix.shard-I-of-N.jsonl` and `mix.shard-I-of-N.json`.
pub const STEM: &str = "mix";

/// The largest shard record read: 64 MiB.
const MAX_RECORD_BYTES: u64 = 64 << 20;
/// The largest shard jsonl read: 4 GiB.
const MAX_LINES_BYTES: u64 = 4 << 30;

/// A pair a shard could not make.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PairFailure {
    /// the pair number k
    pub pair: usize,
    /// the item as the run reported it (`pair 3 (00/000001 00/000002)`)
    pub item: String,
    /// why the pair failed, as reported
    pub error: String,
}

/// What the label configuration `lasermix-labels.yaml` is made of: the map (its text without
/// `content`), the raw ids `content` lists, and the points written per raw id.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LabelsRecord {
    /// the text of `lasermix-labels.yaml` without `content` ([`super::labels_yaml`])
    pub yaml: String,
    /// the raw ids `content` lists (the keys of the map's `learning_map`)
    pub ids: Vec<u32>,
    /// the points this shard wrote per raw semantic id
    pub counts: BTreeMap<u32, u64>,
}

/// A shard's record, `mix.shard-I-of-N.json`: written when the shard starts (`finished` false) and
/// again when it ends.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ShardRun {
    /// the program that wrote the record: `lasermix`
    pub tool: String,
    /// its version (the crate's)
    pub version: String,
    /// which shard of how many (I of N)
    pub shard: ShardRecord,
    /// sha256 of `params`: shards of one run have the same
    pub fingerprint: String,
    /// the inputs and options that decide the outputs (everything but the shard)
    pub params: serde_json::Value,
    /// the pairs of the whole run, and those this shard takes
    pub pairs: usize,
    /// the pairs this shard takes (pair k where k mod N = I)
    pub taken: usize,
    /// whether the shard ended (false while it runs, or after it was interrupted)
    pub finished: bool,
    /// the outputs the shard wrote (its jsonl lines)
    pub outputs: usize,
    /// the pairs the shard could not make
    pub failed: Vec<PairFailure>,
    /// points mode: what `lasermix-labels.yaml` is made of (absent with `--cache`)
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub labels: Option<LabelsRecord>,
    /// with `--cache`: the shard wrote `manifest.shard-I-of-N.json`
    pub cache: bool,
}

impl ShardRun {
    /// The record of a shard starting with `params`.
    pub fn start(s: Shard, params: serde_json::Value, pairs: usize, cache: bool) -> ShardRun {
        ShardRun {
            tool: "lasermix".into(),
            version: env!("CARGO_PKG_VERSION").into(),
            shard: s.into(),
            fingerprint: fingerprint(&params),
            params,
            pairs,
            taken: (0..pairs).filter(|&k| s.takes(k)).count(),
            finished: false,
            outputs: 0,
            failed: Vec::new(),
            labels: None,
            cache,
        }
    }
}

/// sha256 of the JSON of `params`, in hex.
pub fn fingerprint(params: &serde_json::Value) -> String {
    let json = serde_json::to_vec(params).unwrap_or_default();
    sha2::Sha256::digest(&json)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

/// `OUT/mix.shard-I-of-N.jsonl`.
pub fn lines_path(out: &Path, s: Shard) -> PathBuf {
    out.join(shard::file_name(STEM, s, "jsonl"))
}

/// `OUT/mix.shard-I-of-N.json`.
pub fn record_path(out: &Path, s: Shard) -> PathBuf {
    out.join(shard::file_name(STEM, s, "json"))
}

/// Writes `r` to its shard's `OUT/mix.shard-I-of-N.json`, atomically, as pretty JSON.
pub fn write_record(out: &Path, r: &ShardRun) -> Result<()> {
    let s = Shard {
        index: r.shard.index,
        count: r.shard.count,
    };
    let path = record_path(out, s);
    let mut bytes =
        serde_json::to_vec_pretty(r).map_err(|e| Error::invalid(&path, e.to_string()))?;
    bytes.push(b'\n');
    crate::core::atomic::write(&path, &bytes)
}

/// Reads a shard record `mix.shard-I-of-N.json` (a regular file of at most 64 MiB).
pub fn read_record(path: &Path) -> Result<ShardRun> {
    let bytes = crate::input::formats::read_regular(path, MAX_RECORD_BYTES, "a mix shard record")?;
    serde_json::from_slice(&bytes).map_err(|e| Error::Json {
        path: path.into(),
        message: e.to_string(),
    })
}

/// The output number of a file name `NNNNNN.EXT` or a preview `NNNNNN_WHAT.png`.
fn output_number(name: &str) -> Option<usize> {
    let digits: &str = name.split(['.', '_']).next()?;
    (!digits.is_empty() && digits.bytes().all(|b| b.is_ascii_digit()))
        .then(|| digits.parse().ok())
        .flatten()
}

/// Whether a file of OUT (relative parts) is shard `s`'s: its own shard files, the outputs of
/// the pairs it takes (output o is pair o / 2), and the files [`merge`] writes for the whole set
/// (a shard that reruns makes them stale).
pub fn owns(s: Shard, parts: &[&str]) -> bool {
    let pair_of = |name: &str| output_number(name).is_some_and(|o| s.takes(o / 2));
    match parts {
        [n] if matches!(
            *n,
            "mix.jsonl" | files::MANIFEST | crate::input::labels::OWN_CONFIG
        ) =>
        {
            true
        }
        [n] => {
            let me = Some((s.index, s.count));
            shard::parse_file_name(n, STEM, "jsonl") == me
                || shard::parse_file_name(n, STEM, "json") == me
                || shard::parse_file_name(n, "manifest", "json") == me
        }
        ["sequences", "00", "velodyne" | "labels" | "ring", n] => pair_of(n),
        ["preview", n] | ["scans", n] => pair_of(n),
        _ => false,
    }
}

/// The checks before a mix run (unsharded when `shard` is None) writes into `out`, whose run has
/// parameter fingerprint `fp`: an unsharded run refuses a folder holding shard files; a shard
/// refuses the outputs of an unsharded run and the shards of another count or other parameters.
pub fn check_out(out: &Path, shard: Option<Shard>, fp: &str) -> Result<()> {
    let Ok(rd) = std::fs::read_dir(out) else {
        return Ok(());
    };
    let mut names: Vec<String> = rd
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    let shard_file = |n: &str| {
        shard::parse_file_name(n, STEM, "jsonl")
            .or_else(|| shard::parse_file_name(n, STEM, "json"))
            .or_else(|| shard::parse_file_name(n, "manifest", "json"))
    };
    let Some(s) = shard else {
        if let Some(n) = names.iter().find(|n| shard_file(n).is_some()) {
            return Err(Error::advised(
                out,
                format!(
                    "holds the outputs of a sharded lasermix mix ({n}); an unsharded run would mix its outputs with theirs, and replacing outputs never removes shards' outputs"
                ),
                Advice::RunAsShardsOrElsewhere,
            ));
        }
        return Ok(());
    };
    let mut any_shard = false;
    for n in &names {
        let Some((j, m)) = shard_file(n) else {
            continue;
        };
        any_shard = true;
        if m != s.count {
            return Err(Error::advised(
                out,
                format!(
                    "holds shard {j}/{m} of another mix run ({n}); shard {s} of a run into {} shards cannot share its folder",
                    s.count
                ),
                Advice::SameShardCountOrElsewhere,
            ));
        }
        if j == s.index || shard::parse_file_name(n, STEM, "json").is_none() {
            continue;
        }
        let r = read_record(&out.join(n))?;
        if r.fingerprint != fp {
            return Err(Error::advised(
                out,
                format!("shard {j}/{m} there ({n}) was made with other inputs or options"),
                Advice::SameOptionsOrElsewhere,
            ));
        }
    }
    if !any_shard && names.iter().any(|n| n == "mix.jsonl") {
        return Err(Error::advised(
            out,
            "holds the outputs of an unsharded lasermix mix run (mix.jsonl and no mix.shard-I-of-N files); a shard would mix its outputs with theirs",
            Advice::Elsewhere,
        ));
    }
    Ok(())
}

/// What [`merge`] joined.
#[derive(Debug)]
pub struct Merged {
    /// the shard count N
    pub shards: usize,
    /// the pairs of the whole run
    pub pairs: usize,
    /// the lines written to `mix.jsonl` (one per output)
    pub lines: usize,
    /// the pairs the shards could not make, in pair order
    pub failed: Vec<PairFailure>,
    /// with `--cache`: the scans the merged manifest lists
    pub cache: bool,
}

/// Joins the shards of a mix run in `out`: all N jsonl files and records must be there, finished,
/// of one N and one fingerprint; writes `mix.jsonl` (the shards' lines in pair order), the label
/// configuration from the summed label counts, and with `--cache` the merged `manifest.json`.
pub fn merge(out: &Path) -> Result<Merged> {
    use crate::output::merge::{complete_set, differs, fold_set};
    let lines = complete_set(out, STEM, "jsonl")?;
    let runs: Vec<ShardRun> = fold_set(
        out,
        STEM,
        "json",
        |_, p| read_record(p),
        |r| Some(r.shard),
        |acc, s, p, r| {
            if !r.finished {
                return Err(Error::advised(
                    p,
                    format!("shard {s} has not finished (it is running, or it was interrupted)"),
                    Advice::RerunShard,
                ));
            }
            let Some((mut runs, first)) = acc else {
                return Ok(vec![r]);
            };
            let run0: &ShardRun = &runs[0];
            if r.fingerprint != run0.fingerprint || r.cache != run0.cache {
                return Err(differs(p, first, "inputs or options", "mix"));
            }
            if r.pairs != run0.pairs {
                return Err(differs(p, first, "pair count", "mix"));
            }
            runs.push(r);
            Ok(runs)
        },
    )?;
    let n = lines[0].0.count;
    if runs[0].shard.count != n {
        return Err(Error::invalid(
            out,
            format!(
                "the shard lines are of {n} shards (mix.shard-I-of-{n}.jsonl) but the records of {} (mix.shard-I-of-{}.json); not merging",
                runs[0].shard.count, runs[0].shard.count
            ),
        ));
    }
    // the shards' lines, each checked to be of a pair its shard takes and to name an output of
    // that pair, every output once, in pair order
    let mut all: Vec<(usize, String)> = Vec::new();
    let mut seen = std::collections::HashSet::new();
    for (s, p) in &lines {
        let bytes = crate::input::formats::read_regular(p, MAX_LINES_BYTES, "a mix shard's lines")?;
        let text = String::from_utf8(bytes)
            .map_err(|_| Error::invalid(p, "is not UTF-8 text (a mix.jsonl part)"))?;
        for (i, line) in text.lines().enumerate() {
            let bad =
                |why: String| Error::invalid(p, format!("line {}: {why}; not merging", i + 1));
            let v = serde_json::from_str::<serde_json::Value>(line).ok();
            let field = |key: &str| v.as_ref().and_then(|v| v.get(key));
            let pair = field("pair")
                .and_then(serde_json::Value::as_u64)
                .and_then(|k| usize::try_from(k).ok())
                .ok_or_else(|| bad("not a mix.jsonl line with a pair number".into()))?;
            if !s.takes(pair) || pair >= runs[0].pairs {
                return Err(bad(format!("pair {pair} is not one of shard {s}'s")));
            }
            // the output's number, six digits as mix names it: 2 × pair or 2 × pair + 1
            let output = field("output")
                .and_then(serde_json::Value::as_str)
                .filter(|o| o.len() == 6 && o.bytes().all(|b| b.is_ascii_digit()))
                .and_then(|o| o.parse::<usize>().ok())
                .ok_or_else(|| bad("no output number (six digits) in it".into()))?;
            if output / 2 != pair {
                return Err(bad(format!(
                    "output {output:06} is not one of pair {pair}'s ({:06} and {:06})",
                    2 * pair,
                    2 * pair + 1
                )));
            }
            if !seen.insert(output) {
                return Err(bad(format!("output {output:06} is listed a second time")));
            }
            if !runs[0].cache {
                let points = field("points").and_then(serde_json::Value::as_u64);
                check_output(out, *s, output, points).map_err(|why| {
                    Error::advised(
                        p,
                        format!("line {}: {why}; not merging", i + 1),
                        Advice::RerunShard,
                    )
                })?;
            }
            all.push((pair, format!("{line}\n")));
        }
    }
    // stable: the lines of one pair (outputs 2k and 2k + 1) keep their order
    all.sort_by_key(|(k, _)| *k);
    let text: String = all.iter().map(|(_, l)| l.as_str()).collect();
    // every check before the first write: the label maps agree and their counts add up
    let labels_yaml = match runs[0].labels.clone() {
        None => None,
        Some(first) => {
            let mut counts = BTreeMap::new();
            for r in &runs {
                let Some(l) = &r.labels else {
                    return Err(Error::invalid(out, "a shard record has no label counts"));
                };
                if l.yaml != first.yaml || l.ids != first.ids {
                    return Err(Error::invalid(
                        out,
                        "the shards' label maps differ; not merging",
                    ));
                }
                for (&id, &c) in &l.counts {
                    let sum = counts.entry(id).or_insert(0u64);
                    *sum = sum.checked_add(c).ok_or_else(|| {
                        Error::invalid(
                            out,
                            format!("the shards' counts of label {id} add up past 2^64 − 1: not the records of a real run; not merging"),
                        )
                    })?;
                }
            }
            Some(first.yaml + &crate::input::labels::content_yaml(first.ids, &counts))
        }
    };
    let cache = runs[0].cache;
    let manifest = match cache {
        true => Some(crate::output::cache::writer::merged(out)?),
        false => None,
    };
    // a file no mix writes (notes, another command's outputs) is named, and nothing is written
    crate::output::folder::check_merge(out, &crate::output::folder::MIX)?;
    crate::core::atomic::write(&out.join("mix.jsonl"), text.as_bytes())?;
    if let Some(yaml) = labels_yaml {
        crate::core::atomic::write(&out.join(crate::input::labels::OWN_CONFIG), yaml.as_bytes())?;
    }
    if let Some(m) = manifest {
        let path = crate::output::cache::manifest::manifest_path(out, None);
        crate::output::cache::manifest::write_manifest(&path, &m)?;
    }
    let mut failed: Vec<PairFailure> = runs.iter().flat_map(|r| r.failed.clone()).collect();
    failed.sort_by_key(|f| f.pair);
    Ok(Merged {
        shards: n,
        pairs: runs[0].pairs,
        lines: all.len(),
        failed,
        cache,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_shard_owns_the_outputs_of_its_pairs_and_its_own_files_only() {
        let s = Shard { index: 1, count: 3 };
        // pair 1 is outputs 2 and 3; pair 4 is outputs 8 and 9
        for o in ["000002.bin", "000003.label", "000009.ring"] {
            assert!(owns(s, &["sequences", "00", "velodyne", o]), "{o}");
        }
        assert!(!owns(s, &["sequences", "00", "labels", "000004.label"]));
        assert!(owns(s, &["preview", "000008_source.png"]));
        assert!(!owns(s, &["preview", "000000_source.png"]));
        assert!(owns(s, &["scans", "000003"]));
        assert!(!owns(s, &["scans", "000005"]));
        assert!(owns(s, &["mix.shard-1-of-3.jsonl"]));
        assert!(owns(s, &["mix.shard-1-of-3.json"]));
        assert!(owns(s, &["manifest.shard-1-of-3.json"]));
        assert!(!owns(s, &["mix.shard-0-of-3.jsonl"]));
        assert!(!owns(s, &["manifest.shard-1-of-4.json"]));
        assert!(owns(s, &["mix.jsonl"]));
    }
}
