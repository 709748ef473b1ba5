//! `lasermix info CACHE`: lasermix's own cache folders (a `convert` cache, a `mix --cache`
//! output) described from their manifest (`lasermix::output::cache::describe`): the scans, the
//! parameters, the sensor, the classes and what is finished or missing. An incomplete cache (a
//! scan folder missing or unfinished, a scan that failed) is reported and exits 1.

use super::{Outcome, Printer};
use lasermix::output::cache::describe::CacheInfo;
use std::path::Path;

pub fn run(root: &Path, p: &Printer) -> anyhow::Result<Outcome> {
    let c = lasermix::output::cache::describe::describe(root)?;
    p.emit_json(&c)?;
    let what = if c.kind == "mix-cache" {
        "mix --cache output"
    } else {
        "convert cache"
    };
    p.line(format!(
        "{what} at {} (lasermix {}), from the {} dataset {}",
        c.root, c.version, c.dataset, c.source
    ));
    if let Some(m) = c.params.mixed_from {
        p.line(format!(
            "mixed from {} scans with {} labels (as its manifest records them)",
            m.scans.name(),
            m.labels.name()
        ));
    }
    if let Some(n) = c.pairs {
        p.line(format!("pairs: {n} (mix.jsonl)"));
    }
    p.line(format!(
        "scans: {} in {} sequences/scenes ({} with labels); {} points",
        c.scans,
        c.sequences.len(),
        c.labeled_scans,
        c.points
    ));
    for (seq, n) in &c.sequences {
        p.line(sequence_line(seq, *n));
    }
    p.line(parameters(&c));
    if let Some(s) = &c.params.sensor {
        p.line(format!(
            "sensor: {} ({} beams, {:+.2}° / {:+.2}°, {} columns)",
            s.name, s.beams, s.up_deg, s.down_deg, s.width
        ));
    }
    if let Some(l) = &c.labels {
        p.line(format!(
            "labels: {} map, {} classes ({}), ignore written as {}",
            l.name,
            l.class_names.len().saturating_sub(1),
            l.class_names
                .iter()
                .skip(1)
                .cloned()
                .collect::<Vec<_>>()
                .join(", "),
            l.ignore_index
        ));
    }
    p.line(format!(
        "complete: {} of {} scans finished{}{}{}",
        c.finished,
        c.scans,
        match c.failed.len() {
            0 => String::new(),
            n => format!("; {n} failed when converted"),
        },
        match c.lost_sources.len() {
            0 => String::new(),
            1 => "; 1 source file was damaged or unreadable when converted".into(),
            n => format!("; {n} source files were damaged or unreadable when converted"),
        },
        if c.complete {
            ""
        } else {
            " (see the errors and warnings)"
        }
    ));
    report_gaps(&c, p);
    Ok(if c.complete {
        Outcome::Ok
    } else {
        Outcome::Partial
    })
}

/// `range image 64x2048, FOV +3.00° / -25.00°, rows by inclination; voxels 480x360x32; classes ignore0`
fn parameters(c: &CacheInfo) -> String {
    let mut parts = Vec::new();
    match &c.params.range {
        Some(r) => parts.push(format!(
            "range image {}x{}, FOV {:+.2}° / {:+.2}°, rows by {}",
            r.height, r.width, r.fov_up_deg, r.fov_down_deg, r.rows
        )),
        None => parts.push("no range images".into()),
    }
    match &c.params.voxel {
        Some(v) => parts.push(format!(
            "voxels {}x{}x{}{}",
            v.grid[0],
            v.grid[1],
            v.grid[2],
            if v.vote_ignore { " (ignore votes)" } else { "" }
        )),
        None => parts.push("no voxels".into()),
    }
    parts.push(format!("class indexing {}", c.params.class_indexing));
    format!("parameters: {}", parts.join("; "))
}

fn report_gaps(c: &CacheInfo, p: &Printer) {
    if c.incomplete_count > 0 {
        let more = c.incomplete_count - c.incomplete.len();
        p.warn(format!(
            "{} listed scans have no complete folder (missing or unfinished: {}{}); rerun the command that wrote it",
            c.incomplete_count,
            c.incomplete.join(", "),
            if more > 0 { format!(", and {more} more") } else { String::new() }
        ));
    }
    // a scan that failed when the cache was written is missing from it, and so are the scans of
    // a source file read in part or not at all: failures (exit 1)
    super::args::cache_losses(p, &c.losses);
    if c.merged {
        p.line(format!(
            "merged from the shard manifests {}",
            c.shard_manifests.join(", ")
        ));
    } else if !c.shard_manifests.is_empty() {
        p.warn(format!(
            "shard manifests {} are beside manifest.json, which does not join them as they are now: `lasermix merge {}` does",
            c.shard_manifests.join(", "),
            c.root
        ));
    }
}

/// One line of a dataset's or a cache's scans per sequence; a single file's scan, and those of a
/// nuScenes folder without its tables, have no sequence name.
pub(super) fn sequence_line(seq: &str, scans: usize) -> String {
    let name = if seq.is_empty() {
        "(no sequence or scene)"
    } else {
        seq
    };
    format!("  {name:<34} {scans}")
}
