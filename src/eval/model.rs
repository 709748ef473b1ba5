//! ONNX segmentation models through ONNX Runtime: the model's inputs and outputs are read and
//! checked against the evaluation's configuration before any scan is read (rank, names, dtypes,
//! channel count, H, W, K against the class count), then batches are run and their logits turned
//! into classes.
//!
//! Range-view contract: a float32 input [B, C, H, W] (and optionally a float32 input named `mask`,
//! [B, H, W]), one float32 output [B, K, H, W]. Point-wise contract: a float32 input [N, C] or
//! [1, N, C], an output [N, K] or [1, N, K]. K = C + 1: logit 0 is the ignore class (excluded from
//! the argmax unless asked); K = C: logit k is class k + 1. Argmax ties go to the lowest index and
//! a NaN logit wins, as numpy's argmax does.

use crate::core::error::{Advice, Error, Result};
use ort::session::{RunOptions, Session};
use ort::value::{TensorElementType, TensorRef, TensorValueType, ValueType};
use std::path::{Path, PathBuf};

/// Which contract a model follows.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Layout {
    /// range view: input [B, C, H, W] (and optionally `mask` [B, H, W]), output [B, K, H, W]
    Range,
    /// point-wise: input [N, C] or [1, N, C], output [N, K] or [1, N, K]
    Points,
}

/// What the evaluation expects of the model.
#[derive(Clone, Debug)]
pub struct Expect {
    /// None: from the input's rank
    pub layout: Option<Layout>,
    /// the input channels (the C of [B, C, H, W] or [N, C])
    pub channels: usize,
    /// the range image's rows (H), which a range-view model's H must be
    pub height: usize,
    /// the range image's columns (W), which a range-view model's W must be
    pub width: usize,
    /// C, the dataset's classes (ignore not counted)
    pub classes: usize,
    /// the batch asked for (range view); None: the model's own, else 1
    pub batch: Option<usize>,
    /// ONNX Runtime's intra-op threads (0 = its default)
    pub threads: usize,
    /// the most bytes the input and output tensors of one run may take (range view, where the
    /// model fixes their shapes): a model whose shapes need more is refused before any scan
    pub max_batch_bytes: u64,
    /// the longest one run may take; ONNX Runtime is stopped then and the run is an error
    pub run_timeout: Option<std::time::Duration>,
}

/// What was read from the model and checked.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Contract {
    /// the contract it follows
    pub layout: Layout,
    /// the name of the data input (the one not named `mask`)
    pub input: String,
    /// the name of the optional float32 `mask` input [B, H, W] (range view); None: it has none
    pub mask: Option<String>,
    /// the name of the logits output
    pub output: String,
    /// K, when the model fixes it
    pub logits: Option<usize>,
    /// the images per run
    pub batch: usize,
    /// point-wise models: a leading batch axis of 1
    pub batched_points: bool,
}

/// A model loaded, not yet checked.
pub struct Opened {
    path: PathBuf,
    session: Session,
}

impl Opened {
    /// Loads `path` into an ONNX Runtime session (`threads` intra-op threads, 0 = its default).
    pub fn open(path: &Path, threads: usize) -> Result<Opened> {
        if path.is_dir() {
            return Err(Error::invalid(path, "is a folder, not an ONNX model file"));
        }
        if !path.is_file() {
            return Err(Error::io(
                path,
                std::io::Error::new(std::io::ErrorKind::NotFound, "no such model file"),
            ));
        }
        let (env, _) = super::runtime::environment()?;
        let session = Session::builder(env)
            .map_err(|e| ort_err(path, e))?
            .with_intra_threads(threads)
            .map_err(|e| ort_err(path, e))?
            .with_memory_pattern(false)
            .map_err(|e| ort_err(path, e))?
            // the arena super::runtime::cap_arena registered, where it did
            .with_env_allocators()
            .map_err(|e| ort_err(path, e))?
            .commit_from_file(path)
            .map_err(|e| ort_err(path, e))?;
        Ok(Opened {
            path: path.to_path_buf(),
            session,
        })
    }
    /// The contract the model's first non-`mask` input declares by its rank: 4 range view,
    /// 2 or 3 points (None otherwise; [`Opened::check`] names the problem).
    pub fn declared_layout(&self) -> Option<Layout> {
        let input = self.session.inputs().iter().find(|i| i.name() != "mask")?;
        match input.dtype().tensor_shape()?.len() {
            4 => Some(Layout::Range),
            2 | 3 => Some(Layout::Points),
            _ => None,
        }
    }
    /// Checks the model against `want`.
    pub fn check(self, want: &Expect) -> Result<Model> {
        let contract = Model::check(&self.path, &self.session, want)?;
        let run_options = RunOptions::new().map_err(|e| ort_err(&self.path, e))?;
        Ok(Model {
            path: self.path,
            contract,
            session: self.session,
            run_options,
            run_timeout: want.run_timeout,
        })
    }
}

/// A model checked against the evaluation's configuration, ready to run.
pub struct Model {
    /// the ONNX file
    pub path: PathBuf,
    /// what its inputs and output were found to be
    pub contract: Contract,
    session: Session,
    /// the options of every run, through which a run that takes too long is stopped
    run_options: RunOptions,
    run_timeout: Option<std::time::Duration>,
}

fn bad(path: &Path, what: String) -> Error {
    Error::invalid(path, format!("model does not fit: {what}"))
}

/// [`bad`], with what can be done about it.
fn unfit(path: &Path, what: String, advice: Advice) -> Error {
    Error::advised(path, format!("model does not fit: {what}"), advice)
}

/// A tensor outlet's element type and shape (−1 for a dynamic axis).
fn tensor(path: &Path, what: &str, t: &ValueType) -> Result<(TensorElementType, Vec<i64>)> {
    match t {
        ValueType::Tensor { ty, shape, .. } => Ok((*ty, shape.to_vec())),
        other => Err(bad(path, format!("{what} is not a tensor but {other:?}"))),
    }
}

/// A range image side of a model's tensor: `got` rows (`Side::H`) or columns (`Side::W`) where
/// the range image is `want.height` × `want.width`. A mismatch says which `--range` the model
/// needs, both sides at once: `image` is the tensor's (H, W), −1 where an axis is dynamic.
#[derive(Clone, Copy)]
enum Side {
    H,
    W,
}

fn check_side(
    path: &Path,
    what: &str,
    got: i64,
    side: Side,
    image: (i64, i64),
    want: &Expect,
) -> Result<()> {
    let (h, w) = (want.height, want.width);
    let need = match side {
        Side::H => h,
        Side::W => w,
    };
    if got >= 0 && got as usize != need {
        let fixed = |axis: i64, image_side: usize| {
            if axis >= 0 {
                axis as usize
            } else {
                image_side
            }
        };
        return Err(unfit(
            path,
            format!("{what} is {got}, the range image is {h}x{w}"),
            Advice::ModelRange {
                height: fixed(image.0, h),
                width: fixed(image.1, w),
            },
        ));
    }
    Ok(())
}

fn check_dim(path: &Path, what: &str, got: i64, want: usize) -> Result<()> {
    if got >= 0 && got as usize != want {
        return Err(bad(
            path,
            format!("{what} is {got}, the configuration needs {want}"),
        ));
    }
    Ok(())
}

fn check_k(path: &Path, what: &str, got: i64, classes: usize) -> Result<Option<usize>> {
    if got < 0 {
        return Ok(None);
    }
    let k = got as usize;
    if k != classes && k != classes + 1 {
        return Err(bad(
            path,
            format!(
                "{what} has K = {k} logits; the dataset has {classes} classes, so K must be {classes} (classes only) or {} (ignore + classes)",
                classes + 1
            ),
        ));
    }
    Ok(Some(k))
}

fn ort_err(path: &Path, e: impl std::fmt::Display) -> Error {
    // ONNX Runtime's status messages reach us Debug-escaped (`\u{a}` for its line breaks):
    // one line of plain text instead
    let text = e.to_string().replace("\\u{a}", " ").replace("\\n", " ");
    let text = text.split_whitespace().collect::<Vec<_>>().join(" ");
    Error::invalid(path, format!("ONNX Runtime: {text}"))
}

/// A failed run; one the memory arena refused says which operator asked for how much, and the cap.
fn run_err(path: &Path, e: impl std::fmt::Display) -> Error {
    let text = e.to_string();
    let after = |key: &str| text.split_once(key).map(|(_, rest)| rest);
    let asked = after("smaller than requested bytes of ").map(|rest| {
        rest.chars()
            .take_while(char::is_ascii_digit)
            .collect::<String>()
    });
    match (super::runtime::arena_cap(), asked) {
        (Some(cap), Some(asked)) => {
            let node = after("while running ")
                .and_then(|rest| rest.split_once(" node"))
                .map(|(op, _)| format!("its {op} operator"))
                .unwrap_or_else(|| "the run".into());
            unfit(
                path,
                format!("{node} asked ONNX Runtime for {asked} bytes, over the run budget of {cap} bytes"),
                Advice::RunBudget,
            )
        }
        _ => ort_err(path, text),
    }
}

impl Model {
    /// Opens `path` and checks it against `want`; every mismatch is an error naming the model.
    pub fn open(path: &Path, want: &Expect) -> Result<Model> {
        Opened::open(path, want.threads)?.check(want)
    }

    fn check(path: &Path, s: &Session, want: &Expect) -> Result<Contract> {
        let inputs = s.inputs();
        let mask = inputs.iter().find(|i| i.name() == "mask");
        let data: Vec<_> = inputs.iter().filter(|i| i.name() != "mask").collect();
        if data.len() != 1 {
            return Err(bad(
                path,
                format!(
                    "it has {} inputs besides `mask` ({}); one is expected",
                    data.len(),
                    data.iter().map(|i| i.name()).collect::<Vec<_>>().join(", ")
                ),
            ));
        }
        let input = data[0];
        let (ty, shape) = tensor(path, &format!("input `{}`", input.name()), input.dtype())?;
        let what = format!("input `{}`", input.name());
        if ty != TensorElementType::Float32 {
            return Err(bad(path, format!("{what} is {ty:?}, float32 is expected")));
        }
        let layout = match (want.layout, shape.len()) {
            (Some(l), _) => l,
            (None, 4) => Layout::Range,
            (None, 2 | 3) => Layout::Points,
            (None, r) => {
                return Err(bad(
                    path,
                    format!("{what} has rank {r}; [B, C, H, W] (range view) or [N, C] / [1, N, C] (points) is expected"),
                ))
            }
        };
        if s.outputs().len() != 1 {
            return Err(bad(
                path,
                format!(
                    "it has {} outputs; one output of logits is expected",
                    s.outputs().len()
                ),
            ));
        }
        let output = &s.outputs()[0];
        let out_what = format!("output `{}`", output.name());
        let (oty, oshape) = tensor(path, &out_what, output.dtype())?;
        if oty != TensorElementType::Float32 {
            return Err(bad(
                path,
                format!("{out_what} is {oty:?}, float32 is expected"),
            ));
        }
        match layout {
            Layout::Range => {
                if shape.len() != 4 {
                    return Err(bad(
                        path,
                        format!(
                            "{what} has rank {}; the range-view contract needs [B, C, H, W]",
                            shape.len()
                        ),
                    ));
                }
                check_dim(path, &format!("{what} C (axis 1)"), shape[1], want.channels)?;
                let image = (shape[2], shape[3]);
                check_side(
                    path,
                    &format!("{what} H (axis 2)"),
                    shape[2],
                    Side::H,
                    image,
                    want,
                )?;
                check_side(
                    path,
                    &format!("{what} W (axis 3)"),
                    shape[3],
                    Side::W,
                    image,
                    want,
                )?;
                if oshape.len() != 4 {
                    return Err(bad(
                        path,
                        format!(
                            "{out_what} has rank {}; the range-view contract needs [B, K, H, W]",
                            oshape.len()
                        ),
                    ));
                }
                let logits = check_k(path, &out_what, oshape[1], want.classes)?;
                let image = (oshape[2], oshape[3]);
                check_side(
                    path,
                    &format!("{out_what} H (axis 2)"),
                    oshape[2],
                    Side::H,
                    image,
                    want,
                )?;
                check_side(
                    path,
                    &format!("{out_what} W (axis 3)"),
                    oshape[3],
                    Side::W,
                    image,
                    want,
                )?;
                let mask_name = match mask {
                    Some(m) => {
                        let mw = "input `mask`";
                        let (mty, mshape) = tensor(path, mw, m.dtype())?;
                        if mty != TensorElementType::Float32 || mshape.len() != 3 {
                            return Err(bad(
                                path,
                                format!(
                                    "{mw} is {mty:?} of rank {}; float32 [B, H, W] is expected",
                                    mshape.len()
                                ),
                            ));
                        }
                        let image = (mshape[1], mshape[2]);
                        check_side(
                            path,
                            &format!("{mw} H (axis 1)"),
                            mshape[1],
                            Side::H,
                            image,
                            want,
                        )?;
                        check_side(
                            path,
                            &format!("{mw} W (axis 2)"),
                            mshape[2],
                            Side::W,
                            image,
                            want,
                        )?;
                        Some(m.name().to_string())
                    }
                    None => None,
                };
                let fixed = [shape[0], oshape[0]].into_iter().find(|&b| b >= 0);
                let batch = match (fixed, want.batch) {
                    (Some(b), Some(w)) if b as usize != w => {
                        return Err(unfit(
                            path,
                            format!(
                                "its batch axis is fixed at {b}, and batches of {w} were asked for"
                            ),
                            Advice::ModelBatch,
                        ))
                    }
                    (Some(b), _) => b as usize,
                    (None, w) => w.unwrap_or(1),
                };
                if batch == 0 {
                    return Err(bad(path, "its batch axis is 0".into()));
                }
                // the input, the mask and the logits of one run, as the model's shapes size them
                let planes = want.channels
                    + usize::from(mask_name.is_some())
                    + logits.unwrap_or(want.classes + 1);
                let bytes = (batch as u64)
                    .saturating_mul(planes as u64)
                    .saturating_mul((want.height * want.width) as u64)
                    .saturating_mul(4);
                if bytes > want.max_batch_bytes {
                    return Err(unfit(
                        path,
                        format!(
                            "a run of its batch of {batch} needs {bytes} bytes of input and output tensors ({planes} planes of {}x{} float32 per image), over the budget of {} bytes",
                            want.height, want.width, want.max_batch_bytes
                        ),
                        Advice::BatchBudget,
                    ));
                }
                Ok(Contract {
                    layout,
                    input: input.name().to_string(),
                    mask: mask_name,
                    output: output.name().to_string(),
                    logits,
                    batch,
                    batched_points: false,
                })
            }
            Layout::Points => {
                if mask.is_some() {
                    return Err(bad(path, "a point-wise model has no `mask` input".into()));
                }
                let batched = match shape.len() {
                    2 => false,
                    3 => {
                        check_dim(path, &format!("{what} axis 0"), shape[0], 1)?;
                        true
                    }
                    r => {
                        return Err(bad(
                            path,
                            format!("{what} has rank {r}; the point-wise contract needs [N, C] or [1, N, C]"),
                        ))
                    }
                };
                check_dim(
                    path,
                    &format!("{what} C (last axis)"),
                    shape[shape.len() - 1],
                    want.channels,
                )?;
                if oshape.len() != shape.len() {
                    return Err(bad(
                        path,
                        format!("{out_what} has rank {}; [N, K] or [1, N, K] like the input is expected", oshape.len()),
                    ));
                }
                let logits = check_k(path, &out_what, oshape[oshape.len() - 1], want.classes)?;
                Ok(Contract {
                    layout,
                    input: input.name().to_string(),
                    mask: None,
                    output: output.name().to_string(),
                    logits,
                    batch: 1,
                    batched_points: batched,
                })
            }
        }
    }

    /// Runs the model on `input` of `shape` (and `mask` of `mask_shape` where the model has
    /// one); the logits are returned as ONNX Runtime left them (not copied), owned, so that they
    /// can be read on another thread while the next run goes on.
    pub fn run(
        &mut self,
        shape: &[usize],
        input: &[f32],
        mask: Option<(&[usize], &[f32])>,
    ) -> Result<Logits> {
        let p = &self.path;
        let x = TensorRef::from_array_view((shape.to_vec(), input)).map_err(|e| ort_err(p, e))?;
        let inputs = match (&self.contract.mask, mask) {
            (Some(name), Some((ms, m))) => {
                let mt = TensorRef::from_array_view((ms.to_vec(), m)).map_err(|e| ort_err(p, e))?;
                ort::inputs![self.contract.input.as_str() => x, name.as_str() => mt]
            }
            _ => ort::inputs![self.contract.input.as_str() => x],
        };
        let (session, options, output) =
            (&mut self.session, &self.run_options, &self.contract.output);
        let fired = std::sync::atomic::AtomicBool::new(false);
        let run = || -> Result<Logits> {
            let mut outputs = session
                .run_with_options(inputs, options)
                .map_err(|e| run_err(p, e))?;
            let value = outputs
                .remove(output.as_str())
                .ok_or_else(|| bad(p, format!("it returned no output `{output}`")))?
                .downcast::<TensorValueType<f32>>()
                .map_err(|e| ort_err(p, e))?;
            let (oshape, _) = value
                .try_extract_tensor::<f32>()
                .map_err(|e| ort_err(p, e))?;
            let shape = oshape.iter().map(|&d| d.max(0) as usize).collect();
            Ok(Logits {
                path: p.clone(),
                value,
                shape,
            })
        };
        let result = match self.run_timeout {
            None => run(),
            // a watchdog beside the run: it stops ONNX Runtime when the run outlasts the timeout
            Some(timeout) => std::thread::scope(|scope| {
                let (done, wait) = std::sync::mpsc::channel::<()>();
                let fired = &fired;
                scope.spawn(move || {
                    if let Err(std::sync::mpsc::RecvTimeoutError::Timeout) =
                        wait.recv_timeout(timeout)
                    {
                        fired.store(true, std::sync::atomic::Ordering::SeqCst);
                        let _ = options.terminate();
                    }
                });
                let r = run();
                drop(done);
                r
            }),
        };
        if fired.load(std::sync::atomic::Ordering::SeqCst) {
            return Err(unfit(
                p,
                format!(
                    "a run took longer than the run timeout of {} s, and ONNX Runtime was stopped",
                    self.run_timeout.unwrap_or_default().as_secs_f64()
                ),
                Advice::RunTimeout,
            ));
        }
        result
    }
}

/// The logits of one run, in ONNX Runtime's own buffer.
pub struct Logits {
    path: PathBuf,
    value: ort::value::Tensor<f32>,
    /// their shape
    pub shape: Vec<usize>,
}

impl Logits {
    /// Their values, row-major in [`Logits::shape`].
    pub fn values(&self) -> Result<&[f32]> {
        let (_, data) = self
            .value
            .try_extract_tensor::<f32>()
            .map_err(|e| ort_err(&self.path, e))?;
        Ok(data)
    }
}

/// Logit k's class: with K = C + 1 logit 0 is ignore (class 0); with K = C logit k is class k + 1.
#[inline]
pub fn class_of_logit(k: usize, logits: usize, classes: usize) -> u8 {
    if logits == classes + 1 {
        k as u8
    } else {
        (k + 1) as u8
    }
}

/// The first index of the largest value, numpy's way: the first NaN wins; `from` skips leading
/// logits (the ignore logit when it is excluded).
#[inline]
pub fn argmax(values: impl Iterator<Item = f32>, from: usize) -> usize {
    let mut best = from;
    let mut best_v = f32::NEG_INFINITY;
    let mut first = true;
    for (k, v) in values.enumerate().skip(from) {
        if first {
            (best, best_v, first) = (k, v, false);
            if v.is_nan() {
                break;
            }
            continue;
        }
        if v.is_nan() {
            best = k;
            break;
        }
        if v > best_v {
            (best, best_v) = (k, v);
        }
    }
    best
}

/// Classes of `n` positions from logits laid out [K, n] (range view: one image's planes) or
/// [n, K] (points), in lasermix indexing.
pub fn classes_of(
    logits: &[f32],
    k: usize,
    n: usize,
    planar: bool,
    classes: usize,
    predict_ignore: bool,
) -> Vec<u8> {
    let from = usize::from(k == classes + 1 && !predict_ignore);
    if planar {
        let first = class_of_logit(0, k, classes);
        return crate::geometry::fastmath::vectorised(
            #[inline(always)]
            || argmax_planes(logits, k, n, from, first),
        );
    }
    (0..n)
        .map(|i| {
            let best = argmax(logits[i * k..(i + 1) * k].iter().copied(), from);
            class_of_logit(best, k, classes)
        })
        .collect()
}

/// How many of `n` positions hold a NaN or an infinity among their `k` logits, laid out [K, n]
/// (`planar`) or [n, K]. Finite logits, the common case, cost one vectorised pass.
pub fn nonfinite_positions(logits: &[f32], k: usize, n: usize, planar: bool) -> usize {
    let finite = crate::geometry::fastmath::vectorised(
        #[inline(always)]
        || logits.iter().fold(true, |ok, v| ok & v.is_finite()),
    );
    if finite {
        return 0;
    }
    if !planar {
        return logits
            .chunks(k.max(1))
            .take(n)
            .filter(|p| p.iter().any(|v| !v.is_finite()))
            .count();
    }
    let mut bad = vec![false; n];
    for plane in logits.chunks(n.max(1)).take(k) {
        for (b, v) in bad.iter_mut().zip(plane) {
            *b |= !v.is_finite();
        }
    }
    bad.iter().filter(|&&b| b).count()
}

/// [`argmax`] of every position of [K, n] planes, as the class of logit 0 (`first`) plus the
/// winning index: a later plane wins only when strictly greater, or NaN where no NaN came before.
/// Branch-free and block by block (the block's running maxima stay in L1 while the K planes
/// stream past), so that it compiles to vector compares and blends.
#[inline(always)]
fn argmax_planes(logits: &[f32], k: usize, n: usize, from: usize, first: u8) -> Vec<u8> {
    const BLOCK: usize = 512;
    let mut out = Vec::with_capacity(n);
    let (mut best_v, mut best_i) = ([0f32; BLOCK], [0u32; BLOCK]);
    for base in (0..n).step_by(BLOCK) {
        let m = BLOCK.min(n - base);
        let (bv, bi) = (&mut best_v[..m], &mut best_i[..m]);
        bv.copy_from_slice(&logits[from * n + base..from * n + base + m]);
        bi.fill(from as u32);
        for j in from + 1..k {
            let plane = &logits[j * n + base..j * n + base + m];
            for ((bv, bi), &v) in bv.iter_mut().zip(bi.iter_mut()).zip(plane) {
                let take = (v > *bv) | (v.is_nan() & !bv.is_nan());
                *bv = if take { v } else { *bv };
                *bi = if take { j as u32 } else { *bi };
            }
        }
        out.extend(bi.iter().map(|&i| (i as u8).wrapping_add(first)));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn nonfinite_positions_count_each_position_once_in_both_layouts() {
        let (nan, inf) = (f32::NAN, f32::INFINITY);
        // [K = 3, n = 4]: position 1 has a NaN and an inf, position 3 a -inf
        let planes = [0.0, nan, 1.0, 2.0, 1.0, inf, 1.0, -inf, 2.0, 0.0, 3.0, 1.0];
        assert_eq!(nonfinite_positions(&planes, 3, 4, true), 2);
        // [n = 4, K = 3]: the same values read as points: [0 NaN 1] [2 1 inf] [1 -inf 2] [0 3 1]
        assert_eq!(nonfinite_positions(&planes, 3, 4, false), 3);
        assert_eq!(nonfinite_positions(&[1.0; 12], 3, 4, true), 0);
    }

    #[test]
    fn argmax_ties_lowest_and_nan_first_as_numpy() {
        assert_eq!(argmax([1.0, 3.0, 3.0].into_iter(), 0), 1);
        assert_eq!(argmax([5.0, 3.0, 3.0].into_iter(), 1), 1);
        assert_eq!(argmax([1.0, f32::NAN, 9.0, f32::NAN].into_iter(), 0), 1);
        // K = C + 1: logit 0 excluded unless asked; K = C: logit k is class k + 1
        assert_eq!(classes_of(&[9.0, 1.0, 2.0], 3, 1, false, 2, false), vec![2]);
        assert_eq!(classes_of(&[9.0, 1.0, 2.0], 3, 1, false, 2, true), vec![0]);
        assert_eq!(classes_of(&[9.0, 1.0], 2, 1, false, 2, false), vec![1]);
        // planar [K, n]
        assert_eq!(
            classes_of(&[0.0, 5.0, 1.0, 0.0, 2.0, -1.0], 3, 2, true, 2, false),
            vec![2, 1]
        );
    }

    #[test]
    fn planar_argmax_is_the_per_position_argmax_vectorised_or_not() {
        // values from a small set, so that ties are common, and NaNs here and there; n spans
        // more than one block with a partial last block
        let (k, n) = (7, 1500);
        let mut state = 12345u32;
        let logits: Vec<f32> = (0..k * n)
            .map(|_| {
                state = state.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
                match state >> 28 {
                    0 => f32::NAN,
                    v => (v % 4) as f32 - 1.5,
                }
            })
            .collect();
        for (classes, predict_ignore) in [(6, false), (6, true), (7, false)] {
            let from = usize::from(k == classes + 1 && !predict_ignore);
            let want: Vec<u8> = (0..n)
                .map(|i| {
                    let best = argmax((0..k).map(|j| logits[j * n + i]), from);
                    class_of_logit(best, k, classes)
                })
                .collect();
            let got = classes_of(&logits, k, n, true, classes, predict_ignore);
            assert_eq!(got, want);
            let base = crate::geometry::fastmath::with_baseline(|| {
                classes_of(&logits, k, n, true, classes, predict_ignore)
            });
            assert_eq!(base, want);
        }
    }
}
