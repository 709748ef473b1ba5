//! Evaluation: scoring per-point class predictions against a dataset's labels exactly as each
//! benchmark's own tool scores them ([`score`]), reading and writing prediction files in the
//! layouts those tools read ([`predictions`]), and running exported ONNX segmentation models
//! through ONNX Runtime ([`model`], [`runtime`], [`input`], [`backproject`]); [`run`] drives a
//! whole evaluation over a dataset, a model run through [`pipeline`]; [`report`] builds its
//! report and record (`eval.json`) and merges shards' records. Prediction files of SemanticKITTI
//! layouts are scored by a fast path ([`fastscore`], counting with `fastcount`) where it can;
//! means are added in numpy's order ([`numpy_sum`]).

pub mod backproject;
mod fastcount;
pub mod fastscore;
pub mod input;
pub mod model;
pub mod numpy_sum;
pub mod pipeline;
pub mod predictions;
pub mod report;
pub mod run;
pub mod runtime;
pub mod score;
