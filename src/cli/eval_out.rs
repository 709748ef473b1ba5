//! `eval`'s outputs: the parameters its record keeps, the table (or JSON) it prints, and
//! `lasermix merge` of its shards (`eval --shard I/N --out DIR`), which prints the same.

use super::eval_args::EvalArgs;
use super::{Outcome, Printer};
use lasermix::eval::pipeline::RunConfig;
use lasermix::eval::report::Record;
use lasermix::eval::score::Protocol;
use serde_json::{json, Value};
use std::path::Path;

fn path(p: &Path) -> String {
    std::path::absolute(p)
        .unwrap_or_else(|_| p.to_path_buf())
        .display()
        .to_string()
}

/// The options that decide an evaluation's result, as `eval.json` records them: the dataset
/// (absolute root, kind, how it is read), the protocol, the selection, the prediction source
/// (a predictions folder, or the model with its resolved input, range image and back-projection).
/// Shards merge only when theirs are equal.
pub fn parameters(
    a: &EvalArgs,
    ds: &lasermix::input::dataset::Dataset,
    protocol: Protocol,
    model: Option<&RunConfig>,
    dealt: &lasermix::output::shard::Dealt,
) -> Value {
    let o = &a.dataset.opts;
    let source = match (&a.predictions, &a.model, model) {
        (Some(dir), _, _) => json!({ "predictions": path(dir) }),
        (None, Some(m), Some(cfg)) => json!({
            "model": path(m),
            "input": cfg.norm,
            "range": {
                "height": cfg.range.height,
                "width": cfg.range.width,
                "fov_up": cfg.range.fov_up,
                "fov_down": cfg.range.fov_down,
                "rows": cfg.range.rows.name(),
            },
            "backproject": cfg.rule,
            "predict_ignore": cfg.predict_ignore,
        }),
        _ => Value::Null,
    };
    json!({
        "dataset": {
            "root": path(&a.dataset.root),
            "kind": ds.kind.name(),
            "label_dir": o.label_dir,
            "version": o.version,
            "topics": o.topics,
            "label_config": o.label_config.as_deref().map(path),
            "drop_invalid": o.drop_invalid,
        },
        "protocol": protocol.name(),
        "selection": {
            "subset": format!("{:?}", a.subset_or_default(ds)).to_lowercase(),
            "sequences": a.select.sequences,
            "list": a.select.list.as_deref().map(path),
            // what the shards of one run share: a shard run on another state of the dataset
            // records other values, and merge refuses it
            "dealt": dealt,
        },
        "by_distance": a.by_distance,
        "source": source,
    })
}

fn pct(v: Option<f64>) -> String {
    v.map_or("n/a".into(), |v| format!("{:.4}", v))
}

/// Prints a record's report: the JSON object (with `seconds` where timed, `merged` after a
/// merge) or the table.
pub fn print(
    p: &Printer,
    r: &Record,
    seconds: Option<f64>,
    merged: Option<usize>,
) -> anyhow::Result<()> {
    let mut j = r.report();
    if r.tally.dropped > 0 {
        p.warn(format!(
            "{} points of the scans' files were dropped on loading and are not scored (non-finite \
             values under --drop-invalid, returns at the origin), where semantic-kitti-api and the \
             nuScenes devkit score every point of a file",
            r.tally.dropped
        ));
    }
    if let Some(s) = seconds {
        j["seconds"] = json!(s);
    }
    if let Some(n) = merged {
        j["merged"] = json!({"kind": "eval", "shards": n});
    }
    p.emit_json(&j)?;
    let s = r.tally.all.score(r.protocol);
    let timing = seconds.map_or(String::new(), |t| {
        format!(
            " ({t:.1} s, {:.1} scans/s)",
            r.tally.scans as f64 / t.max(1e-9)
        )
    });
    let from = merged.map_or(String::new(), |n| format!(", merged from {n} shards"));
    let shard = r.shard.map_or(String::new(), |s| format!(", shard {s}"));
    p.line(format!(
        "{} scans, {} points ({} scored) under {}{timing}{from}{shard}",
        r.tally.scans,
        r.tally.points,
        s.points,
        r.protocol.name(),
    ));
    // the first column as wide as the longest class name (a label configuration's may be long)
    let w = r
        .classes
        .iter()
        .map(|n| n.chars().count())
        .max()
        .unwrap_or(0)
        .max(22);
    p.line(format!("{:<w$} {:>8}", "class", "IoU"));
    for (n, v) in r.classes.iter().zip(&s.iou) {
        p.line(format!("{:<w$} {:>8}", n, pct(*v)));
    }
    p.line(format!("{:<w$} {:>8}", "mIoU", pct(s.miou)));
    p.line(format!("{:<w$} {:>8}", "accuracy", pct(s.accuracy)));
    if r.protocol == Protocol::NuScenes {
        p.line(format!("{:<w$} {:>8}", "fw IoU", pct(s.fw_iou)));
    }
    if r.protocol == Protocol::Mmdet3d {
        p.line(format!(
            "{:<w$} {:>8}",
            "class accuracy",
            pct(s.class_accuracy)
        ));
    }
    for b in j["by_distance"].as_array().into_iter().flatten() {
        p.line(format!(
            "{:<w$} {:>8}  ({} points)",
            match b["max_m"].as_f64() {
                Some(hi) => format!("{:.0}-{hi:.0} m", b["min_m"].as_f64().unwrap_or(0.0)),
                None => format!("> {:.0} m", b["min_m"].as_f64().unwrap_or(0.0)),
            },
            pct(b["miou"].as_f64()),
            b["points"]
        ));
    }
    Ok(())
}

/// `lasermix merge DIR` of eval shards: adds their confusion matrices, writes `DIR/eval.json`
/// (byte for byte the unsharded run's) and prints what eval prints.
pub fn merge(p: &Printer, dir: &Path) -> anyhow::Result<Outcome> {
    let r = lasermix::eval::report::merge_dir(dir)?;
    let n = lasermix::output::merge::complete_set(dir, "eval", "json")?.len();
    if r.tally.scans == 0 {
        anyhow::bail!(
            "{}: no scan could be scored in any of the {n} shards ({} failed)",
            dir.display(),
            r.failed.len()
        );
    }
    lasermix::output::folder::prepare_merge(dir, &lasermix::output::folder::EVAL)?;
    let written = r.write(dir)?;
    for f in &r.failed {
        p.fail(format!("scan {}", f.id), &f.error);
    }
    print(p, &r, None, Some(n))?;
    p.line(format!("wrote {}", written.display()));
    Ok(Outcome::of(r.failed.is_empty() && r.list_missing == 0))
}
