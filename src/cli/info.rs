//! `lasermix info`: describe a dataset.

use super::values::{count, MAX_JOBS};
use super::{DatasetArgs, Outcome, Printer};

#[derive(clap::Args, Debug)]
pub struct InfoArgs {
    #[command(flatten)]
    pub dataset: DatasetArgs,
    /// Print one JSON object instead of text
    #[arg(long)]
    pub json: bool,
    /// Worker threads (0 = one per core)
    #[arg(long, default_value_t = 0, value_parser = count(0..=MAX_JOBS))]
    pub jobs: usize,
}

pub fn run(a: InfoArgs) -> anyhow::Result<Outcome> {
    let p = Printer {
        json: a.json,
        quiet: false,
    };
    let ds = a.dataset.open()?;
    let pb = p.progress(ds.scans.len(), "reading");
    let info = super::pool(a.jobs)?
        .install(|| lasermix::info::collect(&ds, a.dataset.load_options(), &|| pb.inc(1)));
    pb.finish_and_clear();
    p.emit_json(&info)?;
    p.line(format!("{} dataset at {}", info.kind, info.root));
    p.line(format!(
        "scans: {} in {} sequences/scenes ({} labeled)",
        info.scans,
        info.sequences.len(),
        info.labeled_scans
    ));
    for (seq, n) in &info.sequences {
        p.line(format!(
            "  {:<34} {n}",
            if seq.is_empty() { "(single file)" } else { seq }
        ));
    }
    if info.subsets.len() > 1 || !info.subsets.contains_key("other") {
        let s: Vec<String> = info
            .subsets
            .iter()
            .map(|(k, v)| format!("{k} {v}"))
            .collect();
        p.line(format!("subsets: {}", s.join(", ")));
    }
    let pt = &info.points;
    p.line(format!(
        "points: {} total; per scan min {}, median {}, max {}",
        pt.total, pt.min, pt.median, pt.max
    ));
    if !info.labels.is_empty() {
        p.line(format!("labels ({} instances):", info.instances));
        let total: u64 = info.labels.values().sum();
        for (id, n) in &info.labels {
            let name = &info.label_names[id];
            p.line(format!(
                "  {id:>4} {name:<36} {n:>10}  {:5.2}%",
                100.0 * *n as f64 / total.max(1) as f64
            ));
        }
    }
    if let Some(inc) = &info.inclination {
        p.line(format!(
            "inclination: {:.3}° to {:.3}° (0.5/99.5 percentiles {:.3}° / {:.3}°)",
            inc.min_deg, inc.max_deg, inc.p0_5_deg, inc.p99_5_deg
        ));
    }
    if let Some(b) = &info.beams {
        let count = b.count.map_or("unknown".to_string(), |c| {
            format!("{c} (from {})", b.source)
        });
        p.line(format!(
            "beams: {count}; vertical FOV about +{:.1}° / {:.1}°",
            b.fov_up_deg, b.fov_down_deg
        ));
    }
    if info.skipped_nan_points > 0 {
        p.line(format!(
            "skipped {} NaN points of non-dense clouds",
            info.skipped_nan_points
        ));
    }
    // the files failed or listed in part were reported when the dataset was opened
    for prob in info
        .problems
        .iter()
        .filter(|q| !ds.failed.contains(q) && !ds.warnings.contains(q))
    {
        p.warn(prob);
    }
    if info.failed > 0 {
        p.warn(format!(
            "{} of {} scans could not be read",
            info.failed, info.scans
        ));
        return Ok(Outcome::Partial);
    }
    Ok(Outcome::Ok)
}
