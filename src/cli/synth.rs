//! `lasermix synth`: generate a synthetic dataset.

use super::values::{count, jobs, LayoutArg, MAX_SIDE};
use super::{Outcome, Printer};
use lasermix::core::kind::Kind;
use lasermix::synth::{write::generate, SynthOptions};
use std::path::PathBuf;

#[derive(clap::Args, Debug)]
pub struct SynthArgs {
    /// Output directory (the dataset root)
    #[arg(long)]
    pub out: PathBuf,
    /// Layout to write
    #[arg(long = "dataset", value_enum, default_value = "semantickitti")]
    pub kind: LayoutArg,
    /// Number of sequences (KITTI, numbered 00 to 99), scenes (nuScenes, up to 10000) or
    /// recordings (MCAP, numbered 00 to 99)
    #[arg(long, default_value_t = 2, value_parser = count(1..=10_000))]
    pub sequences: usize,
    /// Scans per sequence or scene (KITTI's frames are numbered 000000 to 999999)
    #[arg(long, default_value_t = 10, value_parser = count(1..=1_000_000))]
    pub scans_per_sequence: usize,
    /// Seed of the scenes and of the sensor noise (same seed, same bytes)
    #[arg(long, default_value_t = 1205, value_parser = super::values::seed_value)]
    pub seed: u64,
    /// Azimuth columns per revolution, at least 8 (default: 2048 for 64 beams, 1084 for 32); fewer
    /// make tiny files
    #[arg(long, value_parser = count(8..=MAX_SIDE as u64))]
    pub columns: Option<usize>,
    /// Worker threads (0 = one per core)
    #[arg(long, default_value_t = 0, value_parser = jobs())]
    pub jobs: usize,
    /// No progress bar and no text summary
    #[arg(long)]
    pub quiet: bool,
    /// Print a JSON summary
    #[arg(long)]
    pub json: bool,
    /// Replace lasermix's previous outputs in OUT (only those; anything else there is refused)
    #[arg(long)]
    pub overwrite: bool,
    /// With --dataset mcap: the sensor recorded, one OUT/synth-SENSOR-SS.mcap per sequence (Ouster
    /// as ouster-ros's organised cloud with no-return points at the origin, the others as
    /// velodyne_pointcloud's flat cloud) [default: os1-64]
    #[arg(long, value_name = "SENSOR", value_parser = super::values::sensor_choice())]
    pub sensor: Option<lasermix::input::sensor::Choice>,
}

pub fn run(a: SynthArgs) -> anyhow::Result<Outcome> {
    let p = Printer {
        json: a.json,
        quiet: a.quiet,
    };
    let kind = Kind::from(a.kind);
    // KITTI's sequences and MCAP's recordings are numbered with two digits
    if kind != Kind::NuScenes && a.sequences > 100 {
        anyhow::bail!(
            "--sequences {}: the {} layout numbers its sequences 00 to 99 (up to 100; nuScenes takes up to 10000 scenes)",
            a.sequences,
            kind.name()
        );
    }
    let opts = SynthOptions {
        kind,
        sequences: a.sequences,
        scans_per_sequence: a.scans_per_sequence,
        seed: a.seed,
        columns: a.columns,
    };
    use lasermix::synth::lidar::Sensor;
    let sensor = match (kind, a.sensor) {
        (Kind::Mcap, Some(lasermix::input::sensor::Choice::Preset(s))) => {
            Some((s.name.to_string(), Sensor::preset(s)))
        }
        (Kind::Mcap, Some(lasermix::input::sensor::Choice::Defined(d))) => {
            Some((d.name.clone(), Sensor::defined(&d)))
        }
        (Kind::Mcap, None) => {
            let s = lasermix::input::presets::sensor("os1-64").expect("a preset");
            Some((s.name.to_string(), Sensor::preset(s)))
        }
        (Kind::Mcap, Some(_)) => {
            anyhow::bail!("--sensor auto: synth needs a sensor preset or a sensor file")
        }
        (_, Some(_)) => anyhow::bail!("--sensor applies to --dataset mcap only"),
        (_, None) => None,
    };
    // one writer per folder, from before the first deletion to the last file
    let _lock = lasermix::output::folder::ready_locked(
        &a.out,
        a.overwrite,
        &lasermix::output::folder::SYNTH,
        None,
        &lasermix::output::lock::SYNTH,
    )?;
    let pb = p.progress(a.sequences * a.scans_per_sequence, "synth");
    let start = std::time::Instant::now();
    let summary = super::pool(a.jobs)?.install(|| match &sensor {
        Some((name, model)) => lasermix::synth::mcap::write_recordings(&a.out, name, model, &opts),
        None => generate(&a.out, &opts, &|| pb.inc(1)),
    })?;
    pb.finish_and_clear();
    let secs = start.elapsed().as_secs_f64();
    p.emit_json(&serde_json::json!({"out": a.out.display().to_string(), "dataset": kind.name(), "scans": summary.scans, "points": summary.points, "seconds": secs}))?;
    p.line(format!(
        "wrote {} {} scans ({} points) to {} in {secs:.1} s",
        summary.scans,
        kind.name(),
        summary.points,
        a.out.display()
    ));
    Ok(Outcome::Ok)
}
