//! `lasermix eval`: score a model (ONNX, through ONNX Runtime) or prediction files on a dataset
//! under a benchmark's rules, printed as a table or as one JSON object, recorded in
//! `--out DIR/eval.json`; with `--shard I/N`, one shard's record (src/cli/eval_out.rs prints and
//! merges).

use super::eval_args::*;
use super::eval_settings::{check_repeated_channels, normalise, rule};
use anyhow::Context;

use super::{Outcome, Printer};
use lasermix::eval::model::{Expect, Layout, Opened};
use lasermix::eval::pipeline::RunConfig;
use lasermix::eval::predictions::{PredictionDir, PredictionWriter};
use lasermix::eval::report::Record;
use lasermix::eval::run::Evaluation;
use lasermix::eval::score::Protocol;
use lasermix::input::subsets::Subset;

/// The options that shape the range image a range-view model sees and the back-projection of
/// its classes, each with whether it was given: refused where no range image is made.
fn range_view_options(a: &EvalArgs) -> [(bool, &'static str); 8] {
    [
        (a.backproject.is_some(), "--backproject"),
        (a.knn_k.is_some(), "--knn-k"),
        (a.knn_search.is_some(), "--knn-search"),
        (a.knn_sigma.is_some(), "--knn-sigma"),
        (a.knn_cutoff.is_some(), "--knn-cutoff"),
        (a.sensor.sensor.is_some(), "--sensor"),
        (a.range.is_some(), "--range"),
        (a.fov.is_some(), "--fov"),
    ]
}

/// The scans chosen by --subset, --sequences and --list (this shard's, where sharded); the count
/// of list entries not found; and the stamp of what all shards share
/// ([`lasermix::output::shard::Dealt`]).
fn select(
    a: &EvalArgs,
    p: &Printer,
    ds: &lasermix::input::dataset::Dataset,
) -> anyhow::Result<(Vec<usize>, usize, lasermix::output::shard::Dealt)> {
    let subset = match a.subset_or_default(ds) {
        SubsetArg::Train => Some(Subset::Train),
        SubsetArg::Val => Some(Subset::Val),
        SubsetArg::Test => Some(Subset::Test),
        SubsetArg::All => None,
    };
    let mut indices: Vec<usize> = (0..ds.scans.len())
        .filter(|&i| subset.is_none_or(|s| ds.scans[i].subset == s))
        .collect();
    let missing = a.select.apply(p, ds, &mut indices)?;
    if indices.is_empty() {
        let subset_name = subset.map_or("all", |s| s.name());
        anyhow::bail!(
            "no scan of {} is selected (subset {subset_name}{}{}; {} scans in all; --subset all takes every scan)",
            ds.root.display(),
            if a.select.sequences.is_empty() { "" } else { ", --sequences" },
            if a.select.list.is_some() { ", --list" } else { "" },
            ds.scans.len()
        );
    }
    let ids: Vec<&str> = indices.iter().map(|&i| ds.scans[i].id.as_str()).collect();
    let stamp = lasermix::output::shard::Dealt::of(&ids);
    if let Some(s) = a.shard {
        indices = super::select::deal(p, ds, indices, s);
    }
    Ok((indices, missing, stamp))
}

/// Checks `--out` against the inputs and readies it under its writers' locks (after every other
/// check; [`lasermix::output::folder::ready_locked`]): a shard's folder is shared with the other shards,
/// a whole run's replaces a previous eval.json only with --overwrite. The lock is held as long as
/// the returned value lives.
fn ready_out(
    a: &EvalArgs,
    inputs: &[&std::path::Path],
) -> anyhow::Result<Option<lasermix::output::lock::CacheLock>> {
    let Some(out) = &a.out else {
        return Ok(None);
    };
    lasermix::output::folder::check_disjoint(out, inputs)?;
    if let Some(wp) = &a.write_predictions {
        lasermix::output::folder::check_disjoint(out, &[wp])?;
    }
    let held = lasermix::output::folder::ready_locked(
        out,
        a.overwrite,
        &lasermix::output::folder::EVAL,
        a.shard,
        &lasermix::output::lock::EVAL,
    )?;
    Ok(Some(held))
}

pub fn run(a: EvalArgs) -> anyhow::Result<Outcome> {
    let p = Printer {
        json: a.json,
        quiet: a.quiet,
    };
    let layout = a.input.map(|i| match i {
        InputArg::Range => Layout::Range,
        InputArg::Points => Layout::Points,
    });
    if a.overwrite && a.write_predictions.is_none() && a.out.is_none() {
        anyhow::bail!("--overwrite replaces the outputs of --write-predictions or --out: give one");
    }
    if a.shard.is_some() {
        if a.write_predictions.is_some() {
            anyhow::bail!("--write-predictions with --shard: write the prediction files in an unsharded run (the nuScenes submission.json is one file per split)");
        }
        if a.overwrite {
            anyhow::bail!("--overwrite with --shard: a shard replaces its own eval.shard-I-of-N.json, and never another's");
        }
    }
    if a.predictions.is_some() {
        for (given, what) in [
            (a.write_predictions.is_some(), "--write-predictions"),
            (a.predict_ignore, "--predict-ignore"),
            (a.batch.is_some(), "--batch"),
            (a.input.is_some(), "--input"),
            (!a.channels.is_empty(), "--channels"),
            (a.preset.is_some(), "--preset"),
        ]
        .into_iter()
        .chain(range_view_options(&a))
        {
            if given {
                anyhow::bail!("{what} is for --model runs; --predictions scores files as they are");
            }
        }
    }
    let rule = rule(&a)?;
    check_repeated_channels(&a)?;
    let pool = super::pool(a.jobs)?;
    let ds = a.dataset.open()?;
    if let Some(dir) = &a.write_predictions {
        lasermix::output::folder::check_disjoint(dir, &[&ds.root])
            .context("--write-predictions")?;
    }
    let protocol = match a.protocol {
        Some(ProtocolArg::SemanticKitti) => Protocol::SemanticKitti,
        Some(ProtocolArg::NuScenes) => Protocol::NuScenes,
        Some(ProtocolArg::Mmdet3d) => Protocol::Mmdet3d,
        None => Protocol::of(ds.source.labels),
    };
    if protocol == Protocol::NuScenes && a.predict_ignore {
        anyhow::bail!("--predict-ignore with --protocol nuscenes: the devkit refuses predictions of the ignore class");
    }
    let classes = ds.label_map.num_classes();
    let (indices, missing, stamp) = select(&a, &p, &ds)?;
    let load = a.dataset.load_options();
    let t = std::time::Instant::now();
    let pb = p.progress(indices.len(), "eval");
    let mut model_cfg = None;
    // what a model's positions are, for the warning about non-finite logits
    let mut positions = "pixels";
    // the output folders' locks, held until their files are written
    let mut held = Vec::new();
    let eval: Evaluation = if let Some(pdir) = &a.predictions {
        let dir = PredictionDir::open(pdir, &ds, a.dataset.opts.follow_symlinks)?;
        held.extend(ready_out(&a, &[&ds.root, pdir])?);
        pool.install(|| {
            lasermix::eval::run::score_predictions(
                &ds,
                &indices,
                &dir,
                load,
                a.by_distance,
                &|| pb.inc(1),
            )
        })
    } else {
        let model_path = a
            .model
            .as_ref()
            .expect("clap requires --model or --predictions");
        // the range image: the sensor's (`--sensor`, `auto` on recordings, the one a mix output
        // records), else the dataset's preset, as convert makes it
        let decided = lasermix::input::sensor::detect(
            &ds,
            a.sensor.sensor.clone(),
            a.dataset.load_options(),
            4,
        )?;
        super::advice::warn_sensor(&p, &decided);
        let mut range = decided.range;
        super::args::rows_for_image(&p, &mut range, a.range, a.fov.is_some())?;
        if let Some(r) = a.range {
            (range.height, range.width) = (r.height, r.width);
        }
        if let Some(f) = a.fov {
            (range.fov_up, range.fov_down) = (f.up, f.down);
        }
        // the model is read and checked before any scan: the layout it declares decides the
        // default channels, so the channel count is checked against those
        lasermix::eval::runtime::cap_arena(a.max_run_bytes)?;
        let opened = Opened::open(model_path, a.threads)?;
        let probe_layout = layout.or(opened.declared_layout());
        if probe_layout == Some(Layout::Points) {
            // no option is silently without effect: these shape a range image, which a
            // point-wise model never sees
            for (given, what) in range_view_options(&a) {
                if given {
                    anyhow::bail!(
                        "{what} is for range-view models; {} is point-wise ({})",
                        model_path.display(),
                        if layout.is_some() {
                            "--input points"
                        } else {
                            "its input is [N, C]"
                        }
                    );
                }
            }
        }
        let norm = normalise(&a, probe_layout)?;
        let mut model = opened.check(&Expect {
            layout: probe_layout,
            channels: norm.channels.len(),
            height: range.height,
            width: range.width,
            classes,
            batch: a.batch,
            threads: a.threads,
            max_batch_bytes: a.max_batch_bytes,
            run_timeout: (a.run_timeout > 0)
                .then(|| std::time::Duration::from_secs(a.run_timeout as u64)),
        })?;
        let writer = match &a.write_predictions {
            Some(dir) => {
                held.push(lasermix::output::folder::ready_locked(
                    dir,
                    a.overwrite,
                    &lasermix::output::folder::PREDICTIONS,
                    None,
                    &lasermix::output::lock::PREDICTIONS,
                )?);
                Some(PredictionWriter::new(dir, ds.kind)?)
            }
            None => None,
        };
        held.extend(ready_out(&a, &[&ds.root, model_path])?);
        let cfg = RunConfig {
            norm,
            range,
            rule,
            predict_ignore: a.predict_ignore,
            classes,
        };
        let eval = pool.install(|| {
            lasermix::eval::pipeline::run_model(
                &ds,
                &indices,
                &mut model,
                &cfg,
                load,
                a.by_distance,
                writer.as_ref(),
                &|n| pb.inc(n as u64),
            )
        })?;
        model_cfg = Some(cfg);
        positions = match model.contract.layout {
            lasermix::eval::model::Layout::Points => "points",
            lasermix::eval::model::Layout::Range => "pixels",
        };
        // the session is left to the process's end: releasing it frees ONNX Runtime's arenas
        // one by one (3-5 ms after a run of a full-size model), the exit all at once
        std::mem::forget(model);
        eval
    };
    pb.finish_and_clear();
    let seconds = t.elapsed().as_secs_f64();
    // scans that could not be scored are failures (exit 1), as in every command
    for f in &eval.failed {
        p.fail(
            format!("scan {}", f.id),
            super::advice::explain_reported(&f.error),
        );
    }
    if eval.nonfinite.positions > 0 {
        let model = a.model.as_deref().map(std::path::Path::display);
        p.warn(format!(
            "{}: {} {} of {} scans had a NaN or infinite logit; their classes are numpy's argmax of those logits (a NaN wins, else the first of equal infinities), most likely not what the model meant",
            model.map_or_else(|| "the model".into(), |m| m.to_string()),
            eval.nonfinite.positions,
            positions,
            eval.nonfinite.scans,
        ));
    }
    // a shard with no scan scored still records its failures, for the merge to name them
    if eval.tally.scans == 0 && a.shard.is_none() {
        anyhow::bail!("no scan could be scored ({} failed)", eval.failed.len());
    }
    if eval.tally.scans > 0 && eval.tally.all.score(protocol).points == 0 {
        p.warn(format!(
            "no point was scored: every label of the {} scans is ignored under {} (scans without \
             labels, as a mix of unlabeled scans writes them, or only ignored classes); the IoUs \
             of 0 mean nothing",
            eval.tally.scans,
            protocol.name()
        ));
    }
    let failed_none = eval.failed.is_empty();
    let mut record = Record {
        protocol,
        classes: ds.label_map.class_names[1..].to_vec(),
        tally: eval.tally,
        failed: eval.failed,
        list_missing: missing,
        parameters: super::eval_out::parameters(&a, &ds, protocol, model_cfg.as_ref(), &stamp),
        shard: a.shard,
    };
    record.sort_failures();
    let written = match &a.out {
        Some(out) => Some(record.write(out)?),
        None => None,
    };
    super::eval_out::print(&p, &record, Some(seconds), None)?;
    if let Some(w) = written {
        p.line(format!("wrote {}", w.display()));
        if let Some(s) = a.shard {
            p.line(format!(
                "when all {} shards are done: lasermix merge {}",
                s.count,
                a.out
                    .as_deref()
                    .unwrap_or(std::path::Path::new("."))
                    .display()
            ));
        }
    }
    Ok(if failed_none && missing == 0 {
        Outcome::Ok
    } else {
        Outcome::Partial
    })
}
