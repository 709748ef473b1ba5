//! `lasermix merge DIR`: find out what the shards of a job array wrote into DIR and join them
//! exactly. Each kind of sharded output names its shard files `STEM.shard-I-of-N.EXT`
//! ([`lasermix::output::shard::file_name`]); the first kind whose files DIR holds is merged, after
//! [`lasermix::output::merge::complete_set`] has checked that all N are there.

use super::{Outcome, Printer};
use std::path::{Path, PathBuf};

#[derive(clap::Args, Debug)]
pub struct MergeArgs {
    /// The folder the shards wrote into: a convert cache (manifest.shard-I-of-N.json), a mix OUT
    /// (mix.shard-I-of-N.jsonl), stats (stats.shard-I-of-N.json) or eval (eval.shard-I-of-N.json)
    /// outputs
    pub dir: PathBuf,
    /// Print a JSON summary
    #[arg(long)]
    pub json: bool,
    /// No text summary
    #[arg(long)]
    pub quiet: bool,
}

/// What a folder of shard outputs holds, told by the names of its shard files.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Holds {
    /// a `convert` cache: `manifest.shard-I-of-N.json`
    Cache,
    /// `mix` outputs: `mix.shard-I-of-N.jsonl` (with `--cache` also the shards' manifests)
    Mix,
    /// `stats --shard`: `stats.shard-I-of-N.json` with `heatmaps.shard-I-of-N.npy`
    Stats,
    /// `eval --shard`: `eval.shard-I-of-N.json`
    Eval,
}

/// The kinds of shard output, with the stem and extension of their shard files.
/// `mix --cache` shards also write manifests: mix comes before the cache.
const KINDS: &[(Holds, &str, &str)] = &[
    (Holds::Mix, "mix", "jsonl"),
    (Holds::Cache, "manifest", "json"),
    (Holds::Stats, "stats", "json"),
    (Holds::Eval, "eval", "json"),
];

fn detect(dir: &Path) -> lasermix::core::error::Result<Holds> {
    let names: Vec<String> = std::fs::read_dir(dir)
        .map_err(|e| lasermix::core::error::Error::io(dir, e))?
        .filter_map(|e| e.ok())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    for (holds, stem, ext) in KINDS {
        let prefix = format!("{stem}.shard-");
        let suffix = format!(".{ext}");
        if names
            .iter()
            .any(|n| n.starts_with(&prefix) && n.ends_with(&suffix))
        {
            return Ok(*holds);
        }
    }
    let looked: Vec<String> = KINDS
        .iter()
        .map(|(_, stem, ext)| format!("{stem}.shard-I-of-N.{ext}"))
        .collect();
    Err(lasermix::core::error::Error::invalid(
        dir,
        format!(
            "no shard outputs to merge (looked for {})",
            looked.join(", ")
        ),
    ))
}

pub fn run(a: MergeArgs) -> anyhow::Result<Outcome> {
    let p = Printer {
        json: a.json,
        quiet: a.quiet,
    };
    // a folder another writer holds (a shard still running, another merge) is refused naming it;
    // the merge then holds the folder exclusively from its first write to its last
    let holds = lasermix::output::lock::unless_busy(
        &a.dir,
        &lasermix::output::lock::MERGE,
        detect(&a.dir),
    )?;
    let _lock = lasermix::output::lock::lock_as(&a.dir, None, &lasermix::output::lock::MERGE)?;
    match holds {
        Holds::Cache => merge_cache(&p, &a.dir),
        Holds::Mix => merge_mix(&p, &a.dir),
        Holds::Stats => merge_stats(&p, &a.dir),
        Holds::Eval => super::eval_out::merge(&p, &a.dir),
    }
}

fn merge_mix(p: &Printer, out: &Path) -> anyhow::Result<Outcome> {
    let m = lasermix::mix::shards::merge(out)?;
    // the pairs the shards' runs failed, as mix's own summary lists them
    let failures: Vec<serde_json::Value> = m
        .failed
        .iter()
        .map(|f| serde_json::json!({"item": f.item, "error": f.error}))
        .collect();
    p.emit_json(&serde_json::json!({"merged": "mix", "shards": m.shards, "pairs": m.pairs, "outputs": m.lines, "failed": m.failed.len(), "failures": failures}))?;
    for f in &m.failed {
        p.line(format!("failed: {}: {}", f.item, f.error));
    }
    p.line(format!(
        "merged {} shards: {} outputs of {} pairs ({} failed) into {}{}",
        m.shards,
        m.lines,
        m.pairs,
        m.failed.len(),
        out.join("mix.jsonl").display(),
        if m.cache { " and manifest.json" } else { "" }
    ));
    Ok(Outcome::of(m.failed.is_empty()))
}

/// Adds up the shards' counts and heatmaps and writes, beside the shard files, exactly the files
/// one unsharded `stats --out DIR` writes.
fn merge_stats(p: &Printer, dir: &Path) -> anyhow::Result<Outcome> {
    let start = std::time::Instant::now();
    let merged = lasermix::stats::write::merge_dir(dir)?;
    lasermix::output::folder::prepare_merge(dir, &lasermix::output::folder::STATS)?;
    // what the shards' input lacked, which each shard recorded: named once (exit 1)
    for l in &merged.lost {
        let (item, why) = l.split_once(": ").unwrap_or((l, "lost"));
        p.fail(item, why);
    }
    super::stats_out::finish(p, dir, &merged, start)?;
    Ok(Outcome::of(
        merged.failed.is_empty() && merged.lost.is_empty(),
    ))
}

fn merge_cache(p: &Printer, cache: &Path) -> anyhow::Result<Outcome> {
    let m = lasermix::output::cache::writer::merge(cache)?;
    // the scans the shards' runs failed, as convert's own summary lists them
    // and the source files they read in part or not at all, whose lost scans have no id
    let items: Vec<(String, &str)> = m
        .failed
        .iter()
        .map(|f| (format!("scan {}", f.id), f.error.as_str()))
        .chain(
            m.lost_sources
                .iter()
                .map(|f| (f.id.clone(), f.error.as_str())),
        )
        .collect();
    let failures: Vec<serde_json::Value> = items
        .iter()
        .map(|(item, error)| serde_json::json!({"item": item, "error": error}))
        .collect();
    // named on stderr, as convert names them (the JSON document lists them too)
    for (item, error) in &items {
        p.fail(item, *error);
    }
    p.emit_json(&serde_json::json!({"merged": "cache", "scans": m.scans.len(), "failed": m.failed.len(), "lost_sources": m.lost_sources.len(), "failures": failures}))?;
    p.line(format!(
        "merged {} scans ({} failed{}) into {}",
        m.scans.len(),
        m.failed.len(),
        match m.lost_sources.len() {
            0 => String::new(),
            1 => "; 1 source file read in part or not at all".into(),
            n => format!("; {n} source files read in part or not at all"),
        },
        cache
            .join(lasermix::output::cache::files::MANIFEST)
            .display()
    ));
    Ok(Outcome::of(
        m.failed.is_empty() && m.lost_sources.is_empty(),
    ))
}
