//! The files of a run in its output folder, each written atomically: `stats.json`,
//! `classes.csv`, `entropy.csv` (with the sweep), `heatmaps.npy` (uint32 [C+1, H, W]),
//! `stats.md` and the pictures ([`crate::stats::charts`]); a shard's two files
//! (`stats.shard-I-of-N.json`, `heatmaps.shard-I-of-N.npy`) in the folder its run's shards share;
//! reading them back, and merging the summaries of shards.

use super::Summary;
use crate::core::error::{Error, Result};
use std::path::{Path, PathBuf};

/// The files written, relative to the output folder, in the order written.
pub fn write(out: &Path, s: &Summary) -> Result<Vec<PathBuf>> {
    let mut written = Vec::new();
    let mut put = |name: &str, bytes: &[u8]| -> Result<()> {
        crate::core::atomic::write(&out.join(name), bytes)?;
        written.push(PathBuf::from(name));
        Ok(())
    };
    put("classes.csv", super::report::classes_csv(s).as_bytes())?;
    if !s.sweep.is_empty() {
        put("entropy.csv", super::report::entropy_csv(s).as_bytes())?;
    }
    put("stats.md", super::report::stats_md(s).as_bytes())?;
    crate::input::formats::npy::write(
        &out.join("heatmaps.npy"),
        &[s.counts.classes, s.height, s.width],
        &s.heat,
    )?;
    written.push("heatmaps.npy".into());
    for name in crate::stats::charts::write_all(out, s)? {
        written.push(name);
    }
    // last: a folder with stats.json is complete
    crate::core::atomic::write(
        &out.join("stats.json"),
        super::report::stats_json(s).as_bytes(),
    )?;
    written.push("stats.json".into());
    Ok(written)
}

/// The files of shard `shard` of a run, in the folder the N shards share: its summary
/// `stats.shard-I-of-N.json` (as `stats.json`, with `"shard"`) and its heatmaps
/// `heatmaps.shard-I-of-N.npy`, each written atomically (the JSON last). Only these two files are
/// written or replaced; [`merge_dir`] joins the set.
pub fn write_shard(
    out: &Path,
    s: &Summary,
    shard: crate::output::shard::Shard,
) -> Result<Vec<PathBuf>> {
    let npy = crate::output::shard::file_name("heatmaps", shard, "npy");
    let json = crate::output::shard::file_name("stats", shard, "json");
    crate::input::formats::npy::write(
        &out.join(&npy),
        &[s.counts.classes, s.height, s.width],
        &s.heat,
    )?;
    crate::core::atomic::write(&out.join(&json), super::report::stats_json(s).as_bytes())?;
    Ok(vec![npy.into(), json.into()])
}

/// Joins the shard files of one run in `dir` ([`write_shard`]): all N must be there
/// ([`crate::output::shard::complete_set`] names the missing), each recording the shard its name says,
/// and of one dataset, class list, partition and sweep ([`merge`]).
pub fn merge_dir(dir: &Path) -> Result<Summary> {
    // one shard in memory at a time beside the sum: the peak does not grow with the shard count
    let mut merged: Option<(PathBuf, Summary)> = None;
    let mut shards = Vec::new();
    for (shard, path) in crate::output::shard::complete_set(dir, "stats", "json")? {
        let npy = dir.join(crate::output::shard::file_name("heatmaps", shard, "npy"));
        let s = read_files(&path, &npy)?;
        let want = super::ShardRecord {
            index: shard.index,
            count: shard.count,
        };
        if s.shard != Some(want) {
            return Err(Error::invalid(
                &path,
                format!(
                    "records shard {}, but its name says {shard}",
                    s.shard
                        .map_or("none".into(), |r| format!("{}/{}", r.index, r.count))
                ),
            ));
        }
        shards.push((path.clone(), s.shard));
        match &mut merged {
            None => merged = Some((path, s)),
            Some((first, acc)) => add(acc, first, &path, s)?,
        }
    }
    let Some((_, mut acc)) = merged else {
        return Err(Error::invalid(dir, "no stats shard to merge"));
    };
    check_shards(&shards)?;
    acc.failed.sort();
    acc.shard = None;
    Ok(acc)
}

/// Reads the summary of a stats folder (`stats.json` and `heatmaps.npy`).
pub fn read(dir: &Path) -> Result<Summary> {
    read_files(&dir.join("stats.json"), &dir.join("heatmaps.npy"))
}

/// Reads a summary from its JSON (`stats.json` or a shard's) and its heatmaps.
fn read_files(path: &Path, hp: &Path) -> Result<Summary> {
    let path = path.to_path_buf();
    let bytes = crate::input::formats::read_regular(&path, 1 << 30, "a stats.json")?;
    let text = String::from_utf8(bytes).map_err(|_| Error::invalid(&path, "not UTF-8 text"))?;
    let mut s = super::report::parse_stats_json(&path, &text)?;
    let heat: ndarray::Array3<u32> = crate::output::cache::reader::read_array(hp)?;
    if heat.shape() != [s.counts.classes, s.height, s.width] {
        return Err(Error::invalid(
            hp,
            format!(
                "shape {:?}, but {} says [{}, {}, {}]",
                heat.shape(),
                path.display(),
                s.counts.classes,
                s.height,
                s.width
            ),
        ));
    }
    s.heat = heat.into_raw_vec_and_offset().0;
    Ok(s)
}

/// The parts must be the N shards of one sharded run, each once: every part records its shard
/// (`--shard I/N`), all with one N, and the indices are 0…N−1 exactly. Missing and repeated shards
/// are named.
fn check_shards(parts: &[(PathBuf, Option<super::ShardRecord>)]) -> Result<()> {
    let Some(first) = parts.first() else {
        return Ok(());
    };
    let mut n = None;
    let mut seen: std::collections::BTreeMap<usize, &Path> = Default::default();
    for (dir, shard) in parts {
        let Some(sh) = *shard else {
            return Err(Error::invalid(
                dir,
                "is not a shard (its stats.json records no shard): only the shards of one run merge",
            ));
        };
        if *n.get_or_insert(sh.count) != sh.count {
            return Err(Error::invalid(
                dir,
                format!(
                    "is shard {}/{}, but {} is a shard of {}: only the shards of one run merge",
                    sh.index,
                    sh.count,
                    first.0.display(),
                    n.unwrap_or(0)
                ),
            ));
        }
        if let Some(other) = seen.insert(sh.index, dir) {
            return Err(Error::invalid(
                dir,
                format!(
                    "is shard {}/{}, as {} is: each shard merges once",
                    sh.index,
                    sh.count,
                    other.display()
                ),
            ));
        }
    }
    let n = n.unwrap_or(0);
    if seen.len() != n {
        let missing: Vec<String> = (0..n)
            .filter(|k| !seen.contains_key(k))
            .take(20)
            .map(|k| format!("{k}/{n}"))
            .collect();
        return Err(Error::invalid(
            &first.0,
            format!(
                "the shards do not make one complete set of {n}; missing: shard {}",
                missing.join(", ")
            ),
        ));
    }
    Ok(())
}

/// Adds up the summaries of shards (`dirs` name them in messages): they must be of one dataset,
/// class list, partition and sweep. Failed scans are joined and sorted.
pub fn merge(parts: Vec<(PathBuf, Summary)>) -> Result<Summary> {
    let shards: Vec<(PathBuf, Option<super::ShardRecord>)> =
        parts.iter().map(|(d, s)| (d.clone(), s.shard)).collect();
    let mut it = parts.into_iter();
    let Some((first_dir, mut acc)) = it.next() else {
        return Err(Error::invalid(Path::new("."), "no stats folder to merge"));
    };
    for (dir, s) in it {
        add(&mut acc, &first_dir, &dir, s)?;
    }
    // after the parts are known to be of one run: then whether they are its whole set of shards
    check_shards(&shards)?;
    acc.failed.sort();
    acc.shard = None;
    Ok(acc)
}

/// Adds the summary `s` (read from `dir`) into `acc` (first read from `first_dir`): they must be
/// of one dataset, class list, partition and sweep, and no sum may pass u64::MAX.
fn add(acc: &mut Summary, first_dir: &Path, dir: &Path, s: Summary) -> Result<()> {
    let differ = |what: &str| {
        Error::invalid(
            dir,
            format!(
                "its {what} differs from that of {}; only shards of one stats run merge",
                first_dir.display()
            ),
        )
    };
    if s.dataset != acc.dataset {
        return Err(differ("dataset"));
    }
    if s.classes != acc.classes {
        return Err(differ("class list"));
    }
    if s.partition != acc.partition {
        return Err(differ("partition"));
    }
    let keys = |v: &Summary| -> Vec<_> {
        v.sweep
            .iter()
            .map(|e| (e.kind, e.areas, e.azimuth_areas))
            .collect()
    };
    if keys(&s) != keys(acc) {
        return Err(differ("sweep"));
    }
    let overflow = |what: &str| {
        Error::invalid(
            dir,
            format!("adding its {what} to the other shards' passes 2^64 − 1: not the counts of a real run"),
        )
    };
    let sum = |a: u64, b: u64, what: &str| a.checked_add(b).ok_or_else(|| overflow(what));
    acc.scans = sum(acc.scans, s.scans, "scans")?;
    acc.labeled_scans = sum(acc.labeled_scans, s.labeled_scans, "labeled scans")?;
    acc.points = sum(acc.points, s.points, "points")?;
    if !acc.counts.try_merge(&s.counts) {
        return Err(overflow("counts"));
    }
    for (a, b) in acc.sweep.iter_mut().zip(&s.sweep) {
        if !a.counts.try_merge(&b.counts) {
            return Err(overflow("sweep counts"));
        }
    }
    acc.failed.extend(s.failed);
    super::counts::merge_heat(&mut acc.heat, &s.heat);
    Ok(())
}
