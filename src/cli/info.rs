//! `lasermix info`: describe a dataset (or, through `info_cache`, a cache lasermix wrote).

use super::values::jobs;
use super::{DatasetArgs, Outcome, Printer};

#[derive(clap::Args, Debug)]
pub struct InfoArgs {
    #[command(flatten)]
    pub dataset: DatasetArgs,
    #[command(flatten)]
    pub sensor: super::args::SensorOpts,
    /// Print one JSON object instead of text
    #[arg(long)]
    pub json: bool,
    /// Print nothing but warnings and errors (the exit code still tells); with --json, the JSON only
    #[arg(long)]
    pub quiet: bool,
    /// Worker threads (0 = one per core)
    #[arg(long, default_value_t = 0, value_parser = jobs())]
    pub jobs: usize,
}

pub fn run(a: InfoArgs) -> anyhow::Result<Outcome> {
    let p = Printer {
        json: a.json,
        quiet: a.quiet,
    };
    // scans a mix or synth is writing, or stopped writing, are refused as every reader refuses them
    super::args::refuse_unfinished(&a.dataset.root)?;
    // a writer killed midway leaves its lock file naming it: its outputs here may be partial
    for w in lasermix::output::lock::stopped_writers(&a.dataset.root) {
        p.warn(format!(
            "{} stopped before it finished writing here (its lock file {} still names it): \
             what it wrote may be incomplete; rerun it (with --overwrite where it asks)",
            w.who,
            w.lock.display()
        ));
    }
    // lasermix's own caches (convert, mix --cache) are described from their manifest
    if lasermix::output::cache::describe::is_cache(&a.dataset.root) {
        if a.sensor.sensor.is_some() {
            anyhow::bail!(
                "--sensor does not apply to a cache ({}): its range images were made for the sensor its manifest records; run info on the dataset to try another",
                a.dataset.root.display()
            );
        }
        return super::info_cache::run(&a.dataset.root, &p);
    }
    let shards = lasermix::output::cache::describe::shard_manifests(&a.dataset.root);
    if !shards.is_empty() {
        anyhow::bail!(
            "{}: the shards of a cache ({}), not yet merged: `lasermix merge {}` joins them into manifest.json, which `info` describes",
            a.dataset.root.display(),
            shards.join(", "),
            a.dataset.root.display()
        );
    }
    let ds = a.dataset.open()?;
    let pb = p.progress(ds.scans.len(), "reading");
    let info = super::pool(a.jobs)?.install(|| {
        lasermix::info::collect_with(&ds, a.dataset.load_options(), a.sensor.sensor, &|| {
            pb.inc(1)
        })
    });
    pb.finish_and_clear();
    // the files failed or listed in part were reported when the dataset was opened; the rest
    // is warned of here, before the JSON document that repeats the warnings
    let mut warnings: Vec<String> = info
        .problems
        .iter()
        .filter(|q| {
            !ds.failed.iter().any(|f| f.message == q.message) && !ds.warnings.contains(&q.message)
        })
        .map(super::advice::explain_reported)
        .collect();
    if info.failed > 0 {
        warnings.push(format!(
            "{} of {} scans could not be read",
            info.failed, info.scans
        ));
    }
    let outcome = if info.failed > 0 {
        Outcome::Partial
    } else {
        Outcome::Ok
    };
    if a.json {
        warnings.iter().for_each(|w| p.warn(w));
        p.emit_json(&info)?;
        return Ok(outcome);
    }
    p.line(format!("{} dataset at {}", info.kind, info.root));
    if let Some(m) = info.mixed_from {
        p.line(format!(
            "mixed from {} scans with {} labels: their voxel grid, pitch range and scoring protocol apply",
            m.scans.name(),
            m.labels.name()
        ));
    }
    p.line(format!(
        "scans: {} in {} sequences/scenes ({} with labels)",
        info.scans,
        info.sequences.len(),
        info.labeled_scans
    ));
    for (seq, n) in &info.sequences {
        p.line(super::info_cache::sequence_line(seq, *n));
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
        "points: {} total ({} labeled); per scan min {}, median {}, max {}",
        pt.total, info.labeled_points, pt.min, pt.median, pt.max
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
            "inclination: {:.3}° to {:.3}° (0.5/99.5 percentiles {:.3}° / {:.3}°, ±{}°)",
            inc.min_deg,
            inc.max_deg,
            inc.p0_5_deg,
            inc.p99_5_deg,
            inc.percentile_resolution_deg / 2.0
        ));
    }
    // one beam count: the sensor's line below says it where the scans show a sensor (beams of
    // several sensors folded together mean nothing: each sensor's are listed)
    if let Some(b) = info.beams.as_ref().filter(|_| info.sensors.is_empty()) {
        let count = b.count.map_or("unknown".to_string(), |c| {
            format!("{c} (from {})", b.source)
        });
        p.line(format!(
            "beams: {count}; vertical FOV about +{:.1}° / {:.1}°",
            b.fov_up_deg, b.fov_down_deg
        ));
    }
    if info.sensors.len() > 1 {
        p.line(format!("sensors ({}):", info.sensors.len()));
    }
    // whether the range image follows the sensor (a preset matched, or the measured beams), or
    // the dataset's own preset whatever the beams
    let follows = info
        .range_image
        .as_ref()
        .is_none_or(|r| !matches!(r.how, lasermix::input::sensor::How::DatasetPreset(_)));
    for g in info.sensors.iter().filter(|_| info.sensors.len() > 1) {
        p.line(format!(
            "  {:<34} {} scans: {}",
            lasermix::input::paths::printable(&g.group, false),
            g.scans,
            describe_group(g, follows)
        ));
    }
    if let (Some(g), 1) = (info.sensors.first(), info.sensors.len()) {
        p.line(format!("sensor: {}", describe_group(g, follows)));
    }
    if let Some(r) = &info.range_image {
        p.line(format!(
            "range image: {}x{}, FOV {:+.2}° / {:+.2}°, rows by {} ({})",
            r.height,
            r.width,
            r.fov_up_deg,
            r.fov_down_deg,
            r.rows.name(),
            super::advice::how(&r.how)
        ));
    }
    if info.origin_points > 0 {
        p.line(format!(
            "dropped {} returns at the origin (x = y = z = 0, no return)",
            info.origin_points
        ));
    }
    if info.skipped_nan_points > 0 {
        p.line(format!(
            "skipped {} NaN points of non-dense clouds",
            info.skipped_nan_points
        ));
    }
    warnings.iter().for_each(|w| p.warn(w));
    Ok(outcome)
}

/// `64 beams (from ring), +22.42° / -22.41°, ring 0 at the top; matches os1-64`; `follows`:
/// whether the range image is made for the sensor (else the dataset's preset makes it)
fn describe_group(g: &lasermix::info::SensorGroup, follows: bool) -> String {
    let beams = g.beams.map_or("unknown beams".to_string(), |b| {
        format!("{b} beams (from {})", g.source)
    });
    let order = match g.ring_order {
        Some(lasermix::geometry::range_image::RingOrder::TopFirst) => ", ring 0 at the top",
        Some(lasermix::geometry::range_image::RingOrder::BottomFirst) => ", ring 0 at the bottom",
        None => "",
    };
    let preset = g.preset.as_ref().map_or(
        match (g.beams, follows) {
            (Some(_), true) => "; no preset matches: using the measured beams".to_string(),
            (Some(_), false) => "; no preset matches".to_string(),
            (None, _) => "; no beam count: give --sensor".to_string(),
        },
        |p| {
            // a preset's beams that returned nothing (a sensor's top rings, seeing only sky)
            let all = lasermix::input::presets::sensor(p).map(|s| s.beams);
            match (all, g.beams) {
                (Some(all), Some(seen)) if all > seen => {
                    format!(
                        "; matches {p}, whose {all} beams include {} that returned no point",
                        all - seen
                    )
                }
                _ => format!("; matches {p}"),
            }
        },
    );
    format!(
        "{beams}, {:+.2}° / {:+.2}°{order}{preset}",
        g.fov_up_deg, g.fov_down_deg
    )
}
