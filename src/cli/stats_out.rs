//! `stats`' output folder, once readied under the writers' locks (`outputs::ready_locked`): the
//! files of a whole run (also `merge`'s of a run's shards) or of one shard written, and what was
//! written said.

use super::Printer;
use lasermix::stats::Summary;
use std::path::Path;

/// With `--json`, stats.json's document on stdout, with the `warnings` and `failures` printed.
fn emit(p: &Printer, s: &Summary) -> anyhow::Result<()> {
    if p.json {
        let v: serde_json::Value = serde_json::from_str(&lasermix::stats::report::stats_json(s))?;
        p.emit_json(&v)?;
    }
    Ok(())
}

/// A shard's two files, and where the merge is.
pub(super) fn finish_shard(
    p: &Printer,
    out: &Path,
    s: &Summary,
    shard: lasermix::output::shard::Shard,
    start: std::time::Instant,
) -> anyhow::Result<()> {
    let files = lasermix::stats::write::write_shard(out, s, shard)?;
    emit(p, s)?;
    let names: Vec<String> = files.iter().map(|f| f.display().to_string()).collect();
    p.line(format!(
        "shard {shard}: {} scans ({} with labels), {} points ({} labeled) in {:.2} s; wrote {} -> {}; when all {} shards are done: lasermix merge {}",
        s.scans,
        s.labeled_scans,
        s.points,
        s.labeled_points(),
        start.elapsed().as_secs_f64(),
        names.join(", "),
        out.display(),
        shard.count,
        out.display()
    ));
    Ok(())
}

/// Writes a whole run's files into `out` and prints its summary (`stats`, and `merge` of its
/// shards).
pub(super) fn finish(
    p: &Printer,
    out: &Path,
    s: &Summary,
    start: std::time::Instant,
) -> anyhow::Result<()> {
    let files = lasermix::stats::write::write(out, s)?;
    emit(p, s)?;
    let secs = start.elapsed().as_secs_f64();
    p.line(format!(
        "{} scans ({} with labels), {} points ({} labeled), partition {} with {} areas, in {secs:.2} s",
        s.scans,
        s.labeled_scans,
        s.points,
        s.labeled_points(),
        s.partition.kind.name(),
        s.counts.areas
    ));
    if s.labeled_points() > 0 {
        let e = lasermix::stats::entropy::entropies(&s.counts);
        p.line(format!(
            "H(Y) = {:.4} bits, H(Y|A) = {:.4} bits, I(Y; A) = {:.4} bits",
            e.h_y, e.h_y_given_a, e.mutual_information
        ));
    } else {
        p.line(format!("note: {}", lasermix::stats::report::UNLABELED_NOTE));
    }
    if !s.sweep.is_empty() && s.labeled_points() == 0 {
        p.line("sweep: undefined, no labeled point (entropy.csv leaves the entropies empty; no entropy.png)");
    } else if let Some((best, h)) = lasermix::stats::sweep::ranked(&s.sweep).first() {
        p.line(format!(
            "sweep: lowest H(Y|A) = {:.4} bits with {} M = {}{}",
            h.h_y_given_a,
            best.kind.name(),
            best.areas,
            best.azimuth_areas
                .map_or(String::new(), |i| format!(", I = {i}"))
        ));
    }
    let pictures: Vec<String> = files
        .iter()
        .filter(|f| f.extension().is_some_and(|e| e == "png") && f.parent() == Some(Path::new("")))
        .map(|f| f.display().to_string())
        .collect();
    p.line(format!(
        "wrote stats.json, stats.md, classes.csv, heatmaps.npy{} and pictures {} (+ heatmaps/<class>.png) -> {}",
        if s.sweep.is_empty() { "" } else { ", entropy.csv" },
        pictures.join(", "),
        out.display()
    ));
    Ok(())
}
