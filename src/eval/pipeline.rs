//! The model run of an evaluation, a three-stage pipeline over batches of scans: while batch i
//! is inferred, the other rayon workers read and project batch i + 1 (`prepare`) and finish
//! batch i − 1 (`finish`: the argmax of its logits, the back-projection to every point, the
//! prediction files, the counts). The inference thread does only ONNX Runtime's run and the check
//! of the logits' shape; the logits stay in ONNX Runtime's buffer, owned, until they are finished.

use super::backproject::{backproject, Rule};
use super::input::Normalise;
use super::model::{classes_of, nonfinite_positions, Layout, Logits, Model};
use super::predictions::PredictionWriter;
use super::run::{collect, load_gt, Evaluation, Failure, Tally, Truth};
use crate::core::error::Reported;
use crate::core::error::{Error, Result};
use crate::core::scan::Scan;
use crate::geometry::range_image::{project, RangeImage, RangeSpec};
use crate::input::dataset::{Dataset, LoadOptions};
use rayon::prelude::*;

/// How a model's inputs are made and its outputs read.
pub struct RunConfig {
    /// the input channels and their normalisation
    pub norm: Normalise,
    /// the range image scans are projected onto (range-view models)
    pub range: RangeSpec,
    /// how pixel classes reach every point (range-view models)
    pub rule: Rule,
    /// whether logit 0 (ignore) takes part in the argmax of a K = C + 1 model
    pub predict_ignore: bool,
    /// C, the dataset's classes (ignore not counted)
    pub classes: usize,
}

/// A scan made ready for the model.
struct Item {
    idx: usize,
    scan: Scan,
    gt: Vec<u8>,
    img: Option<RangeImage>,
    input: Vec<f32>,
    mask: Vec<f32>,
    /// where points were dropped on loading: their file indices and the file's count
    kept: Option<(Vec<u32>, usize)>,
}

fn prepare(
    ds: &Dataset,
    chunk: &[usize],
    layout: Layout,
    run: &RunConfig,
    load: LoadOptions,
) -> Vec<std::result::Result<Item, Failure>> {
    chunk
        .par_iter()
        .map(|&idx| {
            let r = &ds.scans[idx];
            let Truth { scan, gt, kept } = load_gt(ds, r, load).map_err(|e| Failure {
                id: r.id.clone(),
                error: Reported::from(&e),
            })?;
            let (mut input, mut mask) = (Vec::new(), Vec::new());
            let img = match layout {
                Layout::Range => {
                    crate::geometry::range_image::check_rings(&scan, &run.range, r.points_path())
                        .map_err(|e| Failure {
                        id: r.id.clone(),
                        error: Reported::from(&e),
                    })?;
                    let img = project(&scan, &run.range);
                    run.norm.range_view(&img, &scan, &mut input, &mut mask);
                    Some(img)
                }
                Layout::Points => {
                    run.norm.points(&scan, &mut input);
                    None
                }
            };
            Ok(Item {
                idx,
                scan,
                gt,
                img,
                input,
                mask,
                kept,
            })
        })
        .collect()
}

/// A batch after inference: the scans that could not be prepared, and the others with the
/// logits of their run (range view: one run of [B, K, H, W] for the batch, item j its j-th
/// image; points: one run of [N, K] per item), K logits per position.
struct Inferred {
    failed: Vec<Failure>,
    ok: Vec<Item>,
    runs: Vec<Logits>,
    k: usize,
}

/// Infers one prepared batch: only the model run and the check of the logits' shape, so that
/// the rest of the batch's work ([`finish`]) runs beside the next batch's inference.
fn infer(
    model: &mut Model,
    run: &RunConfig,
    items: Vec<std::result::Result<Item, Failure>>,
) -> Result<Inferred> {
    let mut failed = Vec::new();
    let mut ok = Vec::with_capacity(items.len());
    for i in items {
        match i {
            Ok(it) => ok.push(it),
            Err(f) => failed.push(f),
        }
    }
    let mut batch = Inferred {
        failed,
        ok,
        runs: Vec::new(),
        k: 0,
    };
    if batch.ok.is_empty() {
        return Ok(batch);
    }
    let classes = run.classes;
    let channels = run.norm.channels.len();
    let path = model.path.clone();
    let unfit = |what: String| Error::invalid(&path, format!("model does not fit: {what}"));
    let check_k = |k: usize| {
        if k != classes && k != classes + 1 {
            return Err(unfit(format!("it returned K = {k} logits; the dataset has {classes} classes, so K must be {classes} or {}", classes + 1)));
        }
        Ok(k)
    };
    match model.contract.layout {
        Layout::Range => {
            let (h, w) = (run.range.height, run.range.width);
            let hw = h * w;
            let b = model.contract.batch;
            let ok = &batch.ok;
            // one item fills the batch: its own buffers are the model's input, not copied
            let padded;
            let (input, mask): (&[f32], &[f32]) = if b == 1 && ok.len() == 1 {
                (&ok[0].input, &ok[0].mask)
            } else {
                let mut input = Vec::with_capacity(b * channels * hw);
                let mut mask = Vec::with_capacity(b * hw);
                for it in ok {
                    input.extend_from_slice(&it.input);
                    mask.extend_from_slice(&it.mask);
                }
                // a fixed batch axis: the last batch is padded with empty images
                input.resize(b * channels * hw, 0.0);
                mask.resize(b * hw, 0.0);
                padded = (input, mask);
                (&padded.0, &padded.1)
            };
            let logits = model.run(&[b, channels, h, w], input, Some((&[b, h, w], mask)))?;
            let shape = &logits.shape;
            if shape.len() != 4 || shape[0] != b || shape[2] != h || shape[3] != w {
                return Err(unfit(format!(
                    "it returned logits of shape {shape:?}, [{b}, K, {h}, {w}] is expected"
                )));
            }
            batch.k = check_k(shape[1])?;
            batch.runs.push(logits);
        }
        Layout::Points => {
            for it in &batch.ok {
                let n = it.scan.len();
                let shape: Vec<usize> = if model.contract.batched_points {
                    vec![1, n, channels]
                } else {
                    vec![n, channels]
                };
                let logits = model.run(&shape, &it.input, None)?;
                let oshape = &logits.shape;
                let rows: usize = oshape[..oshape.len().saturating_sub(1)].iter().product();
                if rows != n {
                    return Err(unfit(format!(
                        "it returned logits of shape {oshape:?} for {n} points"
                    )));
                }
                batch.k = check_k(*oshape.last().unwrap_or(&0))?;
                batch.runs.push(logits);
            }
        }
    }
    Ok(batch)
}

/// Finishes an inferred batch: the classes of its logits (argmax), back-projected to every
/// point, written if asked, and counted.
/// Non-finite logits seen by [`finish`], over all batches and workers.
#[derive(Default)]
struct Counted {
    positions: std::sync::atomic::AtomicU64,
    scans: std::sync::atomic::AtomicUsize,
}

fn finish(
    ds: &Dataset,
    run: &RunConfig,
    batch: Inferred,
    by_distance: bool,
    writer: Option<&PredictionWriter>,
    counted: &Counted,
) -> Vec<std::result::Result<Tally, Failure>> {
    let Counted {
        positions: nonfinite,
        scans: nonfinite_scans,
    } = counted;
    let classes = run.classes;
    let Inferred {
        failed,
        ok,
        runs,
        k,
    } = batch;
    let mut out: Vec<std::result::Result<Tally, Failure>> = failed.into_iter().map(Err).collect();
    let finished: Vec<std::result::Result<Tally, Failure>> = ok
        .par_iter()
        .enumerate()
        .map(|(j, it)| {
            let r = &ds.scans[it.idx];
            let fail = |e: Error| Failure {
                id: r.id.clone(),
                error: Reported::from(&e),
            };
            // range view: image j of the batch's run, [K, H·W]; points: its own run, [N, K]
            let (logits, part, positions) = match &it.img {
                Some(img) => (&runs[0], j, img.height * img.width),
                None => (&runs[j], 0, it.scan.len()),
            };
            let len = k * positions;
            let values = logits.values().map_err(fail)?;
            let l = values.get(part * len..(part + 1) * len).ok_or_else(|| {
                fail(Error::invalid(
                    &ds.root,
                    format!(
                        "the model's logits hold {} values, not {len} per scan",
                        values.len()
                    ),
                ))
            })?;
            let bad = nonfinite_positions(l, k, positions, it.img.is_some());
            if bad > 0 {
                nonfinite.fetch_add(bad as u64, std::sync::atomic::Ordering::Relaxed);
                nonfinite_scans.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
            }
            let cls = classes_of(
                l,
                k,
                positions,
                it.img.is_some(),
                classes,
                run.predict_ignore,
            );
            let pred = match &it.img {
                Some(img) => backproject(img, &cls, classes, run.rule),
                None => cls,
            };
            if let Some(wr) = writer {
                wr.write(ds, r, &pred, it.kept.as_ref()).map_err(fail)?;
            }
            let mut t = Tally::new(classes, by_distance);
            t.add_loaded(&it.scan, &it.gt, &pred, it.kept.as_ref());
            Ok(t)
        })
        .collect();
    out.extend(finished);
    out
}

/// Runs the model over `scans` and scores it: while a batch is inferred, the next one is read
/// and projected and the previous one finished (`finish`) on the other rayon workers. A model
/// that fails at run time (or returns logits of a shape other than its contract's) stops the
/// evaluation with its error.
#[allow(clippy::too_many_arguments)]
pub fn run_model(
    ds: &Dataset,
    scans: &[usize],
    model: &mut Model,
    run: &RunConfig,
    load: LoadOptions,
    by_distance: bool,
    writer: Option<&PredictionWriter>,
    tick: &(dyn Fn(usize) + Sync),
) -> Result<Evaluation> {
    let layout = model.contract.layout;
    let chunk = match layout {
        Layout::Range => model.contract.batch,
        Layout::Points => 1,
    };
    let chunks: Vec<&[usize]> = scans.chunks(chunk).collect();
    let mut parts = Vec::with_capacity(scans.len());
    let Some(first) = chunks.first() else {
        return Ok(collect(ds, by_distance, parts));
    };
    // batch i is inferred while batch i + 1 is prepared and batch i − 1 finished
    let counted = Counted::default();
    let mut current = prepare(ds, first, layout, run, load);
    let mut previous: Option<(Inferred, usize)> = None;
    for i in 0..chunks.len() {
        let n = current.len();
        let next_chunk = chunks.get(i + 1).copied();
        let items = std::mem::take(&mut current);
        let prev = previous.take();
        let (done, (next, finished)) = rayon::join(
            || infer(model, run, items),
            || {
                let next = next_chunk.map(|c| prepare(ds, c, layout, run, load));
                let finished =
                    prev.map(|(b, n)| (finish(ds, run, b, by_distance, writer, &counted), n));
                (next, finished)
            },
        );
        if let Some((f, n)) = finished {
            parts.extend(f);
            tick(n);
        }
        previous = Some((done?, n));
        if let Some(next) = next {
            current = next;
        }
    }
    if let Some((b, n)) = previous {
        parts.extend(finish(ds, run, b, by_distance, writer, &counted));
        tick(n);
    }
    let mut evaluation = collect(ds, by_distance, parts);
    evaluation.nonfinite = super::run::NonFinite {
        positions: counted.positions.into_inner(),
        scans: counted.scans.into_inner(),
    };
    Ok(evaluation)
}
