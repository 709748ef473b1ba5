//! `lasermix demo`: the whole pipeline on data lasermix generates itself — synth, info, convert,
//! split, mix, stats — with the pictures a person would look at, and (when ONNX Runtime is there)
//! eval of a small model trained on synthetic scans.

use super::{Outcome, Printer};
use lasermix::core::kind::Kind;
use lasermix::input::dataset::Dataset;
use std::path::PathBuf;

#[derive(clap::Args, Debug)]
pub struct DemoArgs {
    /// Working directory for the generated data and every output
    #[arg(long, default_value = "demo-out")]
    pub out: PathBuf,
    /// Scans per sequence (two sequences are made), at least 5 so that the 10% split labels a scan
    #[arg(long, default_value_t = 20, value_parser = super::values::count(5..))]
    pub scans_per_sequence: usize,
}

pub fn run(a: DemoArgs) -> anyhow::Result<Outcome> {
    let p = Printer {
        json: false,
        quiet: false,
    };
    let data = a.out.join("semantickitti");
    let t = std::time::Instant::now();
    let opts = lasermix::synth::SynthOptions {
        kind: Kind::SemanticKitti,
        sequences: 2,
        scans_per_sequence: a.scans_per_sequence,
        seed: 1205,
        columns: None,
    };
    // one demo at a time in a working directory, from before its first removal to the end
    let _lock = lasermix::output::folder::lock_out(&a.out, None, &lasermix::output::lock::DEMO)?;
    // the demo owns its folders: a second run replaces the first one's outputs
    lasermix::output::folder::prepare(&data, true, &lasermix::output::folder::SYNTH)?;
    let s = lasermix::synth::write::generate(&data, &opts, &|| {})?;
    p.line(format!(
        "1. synth    {} scans, {} points, SemanticKITTI layout -> {} ({:.1} s)",
        s.scans,
        s.points,
        data.display(),
        t.elapsed().as_secs_f64()
    ));

    let ds = Dataset::open(&data, &Default::default())?;
    let info = lasermix::info::collect(&ds, Default::default(), &|| {});
    let beams = info
        .beams
        .as_ref()
        .and_then(|b| b.count)
        .map_or("?".into(), |b| b.to_string());
    p.line(format!("2. info     median {} points per scan, {beams} beams, {} label ids, inclination {:.1}° to {:.1}°", info.points.median, info.labels.len(),
        info.inclination.as_ref().map_or(0.0, |i| i.min_deg), info.inclination.as_ref().map_or(0.0, |i| i.max_deg)));

    let t = std::time::Instant::now();
    let cache = a.out.join("cache");
    let (range, voxel) = (
        lasermix::input::presets::range(ds.kind),
        lasermix::input::presets::voxel(ds.kind),
    );
    let spec = lasermix::convert::ConvertSpec {
        range: Some(range),
        voxel: Some(voxel),
        indexing: Default::default(),
        load: Default::default(),
        sensor: None,
    };
    let all: Vec<usize> = (0..ds.scans.len()).collect();
    let report = lasermix::convert::run(&ds, &all, &spec, &cache, &|_, _| {});
    lasermix::output::cache::manifest::write_manifest(
        &cache.join(lasermix::output::cache::files::MANIFEST),
        &lasermix::convert::manifest(&ds, &spec, &report),
    )?;
    lasermix::convert::preview::write_preview(&ds, &ds.scans[0], &spec, &cache)?;
    p.line(format!("3. convert  {} scans -> {} (range images 64x2048, voxels 240x180x20; {:.1} s); pictures in {}", report.done + report.skipped, cache.display(), t.elapsed().as_secs_f64(), cache.join("preview").display()));

    let splits_dir = a.out.join("splits");
    let subset: Vec<usize> = all.clone();
    let ratios: Vec<lasermix::split::Ratio> = ["10", "50"]
        .iter()
        .map(|r| lasermix::split::Ratio::parse(r))
        .collect::<Result<_, _>>()?;
    let splits = lasermix::split::uniform(&subset, &ratios, 1205);
    lasermix::output::folder::prepare(&splits_dir, true, &lasermix::output::folder::SPLIT)?;
    lasermix::split::files::write(
        &ds,
        &splits,
        &splits_dir,
        lasermix::split::files::Format::Ids,
        "train",
        subset.len(),
        lasermix::split::Track::Uniform,
        1205,
        None,
    )?;
    p.line(format!(
        "4. split    uniform 10% / 50%: {} / {} labeled scans -> {}",
        splits[0].labeled.len(),
        splits[1].labeled.len(),
        splits_dir.display()
    ));

    let t = std::time::Instant::now();
    let mixes = a.out.join("mix");
    let (down, up) = lasermix::input::presets::pitch(ds.kind);
    let mspec = lasermix::mix::MixSpec {
        strategy: lasermix::mix::Strategy::Lasermix,
        areas: lasermix::input::presets::AREAS.to_vec(),
        pitch: lasermix::geometry::areas::PitchRange { up, down },
        azimuth_areas: 2,
        range,
        polarmix: lasermix::mix::polarmix::PolarMixParams::mmdet3d(
            lasermix::input::presets::polarmix_classes(ds.kind),
        ),
        seed: 1205,
        sensor: None,
    };
    let labeled = &splits[0].labeled;
    let pairs: Vec<lasermix::mix::Pair> = splits[0]
        .unlabeled
        .iter()
        .take(8)
        .enumerate()
        .map(|(k, &b)| lasermix::mix::Pair {
            a: labeled[lasermix::core::rng::Rng::derive(
                1205,
                lasermix::core::rng::Stream::MixPick,
                k as u64,
            )
            .below(labeled.len() as u64) as usize],
            b,
            n: None,
            b_unlabeled: true,
        })
        .collect();
    let ropts = lasermix::mix::RunOptions {
        out: &mixes,
        load: Default::default(),
        pseudo_labels: None,
        first_only: false,
        preview: 2,
        label_space: Default::default(),
    };
    lasermix::output::folder::prepare(&mixes, true, &lasermix::output::folder::MIX)?;
    let (records, errors) = lasermix::mix::run(&ds, &pairs, &mspec, &ropts, &|| {});
    lasermix::mix::write_index(&ds, &mixes, &records)?;
    if let Some((k, e)) = errors.first() {
        anyhow::bail!("pair {k}: {e}");
    }
    p.line(format!("5. mix      {} LaserMix outputs from {} labeled/unlabeled pairs -> {} ({:.1} s); pictures in {}", records.len(), pairs.len(), mixes.display(), t.elapsed().as_secs_f64(), mixes.join("preview").display()));
    let t = std::time::Instant::now();
    let stats_dir = a.out.join("stats");
    let sspec = lasermix::stats::StatsSpec {
        partition: lasermix::geometry::partition::Partition {
            kind: lasermix::geometry::partition::PartitionKind::Beam,
            areas: 8,
            azimuth_areas: 2,
            pitch: lasermix::geometry::areas::PitchRange { up, down },
            radius_max: voxel.max[0],
            seed: 1205,
        },
        range,
        sweep: true,
    };
    let source = lasermix::stats::source::Source::Dataset {
        ds: &ds,
        load: Default::default(),
    };
    let classes = lasermix::stats::class_meta(&ds.label_map);
    let (summary, _) =
        lasermix::stats::accumulate::run(&source, &all, &sspec, ds.kind.name(), classes, &|| {});
    lasermix::output::folder::prepare(&stats_dir, true, &lasermix::output::folder::STATS)?;
    lasermix::stats::write::write(&stats_dir, &summary)?;
    let e = lasermix::stats::entropy::entropies(&summary.counts);
    p.line(format!(
        "6. stats    8 beam groups: H(Y) = {:.3} bits, H(Y|A) = {:.3} bits -> {} ({:.1} s); pictures {}, {}, {}",
        e.h_y,
        e.h_y_given_a,
        stats_dir.display(),
        t.elapsed().as_secs_f64(),
        stats_dir.join("distribution.png").display(),
        stats_dir.join("heatmaps.png").display(),
        stats_dir.join("entropy.png").display()
    ));
    evaluate(&p, &ds, &a.out)?;
    p.line(format!("\nNext: lasermix info {}   |   python3 -c \"import numpy as np; print(np.load('{}/scans/00/000000/range.npy', mmap_mode='r').shape)\"", mixes.display(), cache.display()));
    Ok(Outcome::Ok)
}

/// The small model trained on synthetic scans by scripts/train-demo-model (other seeds than the
/// demo's), built in so that the demo needs no file of the repository.
const DEMO_MODEL: &[u8] = include_bytes!("../../fixtures/demo-model/demo_mlp.onnx");

/// Step 6: the demo model scored on the demo's scans, when ONNX Runtime is there.
fn evaluate(p: &Printer, ds: &Dataset, out: &std::path::Path) -> anyhow::Result<()> {
    use lasermix::eval::{input::Normalise, model, pipeline, runtime, score::Protocol};
    let path = out.join("model").join("demo_mlp.onnx");
    lasermix::core::atomic::write(&path, DEMO_MODEL)?;
    if let Err(e) = runtime::environment() {
        p.line(format!("7. eval     skipped: {e}"));
        return Ok(());
    }
    let t = std::time::Instant::now();
    let range = lasermix::input::presets::range(ds.kind);
    let classes = ds.label_map.num_classes();
    runtime::cap_arena(super::eval_args::DEFAULT_RUN_BYTES)?;
    let mut m = model::Opened::open(&path, 0)?.check(&model::Expect {
        layout: Some(model::Layout::Range),
        channels: 5,
        height: range.height,
        width: range.width,
        classes,
        batch: None,
        threads: 0,
        max_batch_bytes: super::eval_args::DEFAULT_BATCH_BYTES,
        run_timeout: Some(std::time::Duration::from_secs(
            super::eval_args::DEFAULT_RUN_TIMEOUT as u64,
        )),
    })?;
    let cfg = pipeline::RunConfig {
        norm: Normalise::rangenet(),
        range,
        rule: lasermix::eval::backproject::Rule::Direct,
        predict_ignore: false,
        classes,
    };
    let all: Vec<usize> = (0..ds.scans.len()).collect();
    let e = pipeline::run_model(
        ds,
        &all,
        &mut m,
        &cfg,
        Default::default(),
        false,
        None,
        &|_| {},
    )?;
    let s = e.tally.all.score(Protocol::SemanticKitti);
    p.line(format!(
        "7. eval     the demo model ({}) on {} scans: mIoU {:.3}, accuracy {:.3} under semantickitti ({:.1} s); lasermix eval {} --model {} --subset all",
        path.display(),
        e.tally.scans,
        s.miou.unwrap_or(0.0),
        s.accuracy.unwrap_or(0.0),
        t.elapsed().as_secs_f64(),
        ds.root.display(),
        path.display()
    ));
    Ok(())
}
