//! `lasermix demo`: generate a small SemanticKITTI-layout dataset and run the pipeline on it.

use super::{Outcome, Printer};
use std::path::PathBuf;

#[derive(clap::Args, Debug)]
pub struct DemoArgs {
    /// Working directory for the generated data and outputs
    #[arg(long, default_value = "demo-out")]
    pub out: PathBuf,
}

pub fn run(a: DemoArgs) -> anyhow::Result<Outcome> {
    let p = Printer {
        json: false,
        quiet: false,
    };
    let data = a.out.join("semantickitti");
    let opts = crate::synth::SynthOptions {
        kind: crate::dataset::Kind::SemanticKitti,
        sequences: 2,
        scans_per_sequence: 10,
        seed: 1205,
        columns: None,
    };
    let t = std::time::Instant::now();
    let s = crate::synth::write::generate(&data, &opts, &|| {})?;
    p.line(format!(
        "1. synth: {} scans, {} points -> {} ({:.1} s)",
        s.scans,
        s.points,
        data.display(),
        t.elapsed().as_secs_f64()
    ));
    let ds = crate::dataset::Dataset::open(&data, &Default::default())?;
    let info = crate::info::collect(&ds, Default::default(), &|| {});
    p.line(format!(
        "2. info: {} scans, median {} points, beams {:?}, {} label ids",
        info.scans,
        info.points.median,
        info.beams.as_ref().and_then(|b| b.count),
        info.labels.len()
    ));
    Ok(Outcome::Ok)
}
