//! The files of a run in its output folder, each written atomically: `stats.json`,
//! `classes.csv`, `entropy.csv` (with the sweep), `heatmaps.npy` (uint32 [C+1, H, W]),
//! `stats.md` and the pictures ([`crate::stats::charts`]); a shard's two files
//! (`stats.shard-I-of-N.json`, `heatmaps.shard-I-of-N.npy`) in the folder its run's shards share;
//! reading them back, and merging the summaries of shards.

use super::Summary;
use crate::core::error::{Error, Result};
use crate::output::shard::ShardRecord;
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
/// ([`crate::output::merge::complete_set`] names the missing), each recording the shard its name says,
/// and of one dataset, class list, partition and sweep ([`merge`]).
pub fn merge_dir(dir: &Path) -> Result<Summary> {
    use crate::output::merge::fold_set;
    // one shard in memory at a time beside the sum: the peak does not grow with the shard count
    let mut acc = fold_set(
        dir,
        "stats",
        "json",
        |shard, path| {
            let npy = dir.join(crate::output::shard::file_name("heatmaps", shard, "npy"));
            read_files(path, &npy)
        },
        |s| s.shard,
        |acc, _, path, s| {
            let Some((mut acc, first)) = acc else {
                return Ok(s);
            };
            add(&mut acc, first, path, s)?;
            Ok(acc)
        },
    )?;
    acc.failed.sort();
    // each shard records what the input lacked: named once
    acc.lost.sort();
    acc.lost.dedup();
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

/// Adds up the summaries of shards (`dirs` name them in messages): they must be of one dataset,
/// class list, partition and sweep. Failed scans are joined and sorted.
pub fn merge(parts: Vec<(PathBuf, Summary)>) -> Result<Summary> {
    let shards: Vec<(PathBuf, Option<crate::output::shard::Shard>)> = parts
        .iter()
        .map(|(d, s)| (d.clone(), s.shard.map(ShardRecord::shard)))
        .collect();
    let mut it = parts.into_iter();
    let Some((first_dir, mut acc)) = it.next() else {
        return Err(Error::invalid(Path::new("."), "no stats folder to merge"));
    };
    let mut dealt = Some(acc.shard.and_then(|r| r.dealt));
    for (dir, s) in it {
        let d = s.shard.and_then(|r| r.dealt);
        crate::output::merge::check_dealt(&dir, &first_dir, &mut dealt, d)?;
        add(&mut acc, &first_dir, &dir, s)?;
    }
    // after the parts are known to be of one run: then whether they are its whole set of shards
    crate::output::merge::check_records(&shards)?;
    acc.failed.sort();
    acc.shard = None;
    Ok(acc)
}

/// Adds the summary `s` (read from `dir`) into `acc` (first read from `first_dir`): they must be
/// of one dataset, class list, partition and sweep, and no sum may pass u64::MAX.
fn add(acc: &mut Summary, first_dir: &Path, dir: &Path, s: Summary) -> Result<()> {
    let differ = |what: &str| crate::output::merge::differs(dir, first_dir, what, "stats");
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
    acc.lost.extend(s.lost);
    super::counts::merge_heat(&mut acc.heat, &s.heat);
    Ok(())
}
