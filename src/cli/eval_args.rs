//! The arguments of `lasermix eval`, apart from the settings they resolve to
//! (src/cli/eval_settings.rs) and the command that runs them (src/cli/eval.rs).

use super::select::SelectArgs;
use super::values::{count, jobs, shard, Fov, RangeSize};
use super::DatasetArgs;
use std::path::PathBuf;

#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum ProtocolArg {
    #[value(name = "semantickitti")]
    SemanticKitti,
    #[value(name = "nuscenes")]
    NuScenes,
    #[value(name = "mmdet3d")]
    Mmdet3d,
}

#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum SubsetArg {
    Train,
    Val,
    Test,
    All,
}

#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum InputArg {
    Range,
    Points,
}

#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum PresetArg {
    Rangenet,
    None,
}

#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum BackprojectArg {
    Direct,
    Nla,
    Knn,
}

/// `--max-batch-bytes`' default: 4 GiB for the tensors of one model run.
pub const DEFAULT_BATCH_BYTES: u64 = 4 << 30;

/// `--max-run-bytes`' default: 8 GiB for ONNX Runtime's memory arena.
pub const DEFAULT_RUN_BYTES: u64 = 8 << 30;

/// `--run-timeout`'s default, in seconds.
pub const DEFAULT_RUN_TIMEOUT: usize = 600;

#[derive(clap::Args, Debug)]
#[command(group(clap::ArgGroup::new("source").required(true).args(["model", "predictions"])))]
pub struct EvalArgs {
    #[command(flatten)]
    pub dataset: DatasetArgs,
    /// An ONNX segmentation model (range-view or point-wise contract, docs/eval.md)
    #[arg(long, value_name = "M.onnx")]
    pub model: Option<PathBuf>,
    /// Score prediction files: DIR/sequences/SS/predictions/FFFFFF.label or DIR/lidarseg/<split>/<token>_lidarseg.bin
    #[arg(long, value_name = "DIR")]
    pub predictions: Option<PathBuf>,
    /// Which scans [default: val; all when --sequences or --list is given, or where no scan is in
    /// a standard subset, as in recordings and single files]
    #[arg(long, value_enum)]
    pub subset: Option<SubsetArg>,
    #[command(flatten)]
    pub select: SelectArgs,
    /// Scoring rules [default: nuscenes for nuScenes, semantickitti otherwise]
    #[arg(long, value_enum)]
    pub protocol: Option<ProtocolArg>,
    /// The model's contract [default: from the rank of its input]
    #[arg(long, value_enum)]
    pub input: Option<InputArg>,
    /// Channel normalisation: rangenet (RangeNet++'s published means/stds) or none (raw)
    /// [default: rangenet for range view, none for points]
    #[arg(long, value_enum)]
    pub preset: Option<PresetArg>,
    /// Input channels from range, x, y, z, intensity [default: all five for range view;
    /// x,y,z,intensity for points]
    #[arg(long, value_delimiter = ',')]
    pub channels: Vec<String>,
    /// Per-channel means (one per channel), replacing the preset's
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    pub mean: Vec<f32>,
    /// Per-channel standard deviations (one per channel, non-zero), replacing the preset's
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    pub std: Vec<f32>,
    #[command(flatten)]
    pub sensor: super::args::SensorOpts,
    /// Range image size HxW (preset: 64x2048, nuScenes 32x1920; a sensor's beams x width)
    #[arg(long, value_name = "HxW")]
    pub range: Option<RangeSize>,
    /// Vertical field of view in degrees, UP,DOWN, of rows by inclination (preset: 3,-25); given
    /// where rows would be by ring (nuScenes, ring columns), they are by inclination
    #[arg(long, value_name = "UP,DOWN", allow_hyphen_values = true)]
    pub fov: Option<Fov>,
    /// Range-view classes to points: direct, nla (FIDNet) or knn (RangeNet++) [default: direct]
    #[arg(long, value_enum)]
    pub backproject: Option<BackprojectArg>,
    /// knn: neighbours voting [default: 5]
    #[arg(long, value_parser = count(1..=1024))]
    pub knn_k: Option<usize>,
    /// knn: the search window side (odd) [default: 5]
    #[arg(long, value_parser = count(1..=31))]
    pub knn_search: Option<usize>,
    /// knn: the Gaussian's sigma (> 0) [default: 1.0]
    #[arg(long, allow_hyphen_values = true)]
    pub knn_sigma: Option<f64>,
    /// knn: votes farther than this (in range difference) do not count; 0 = no cutoff [default: 1.0]
    #[arg(long, allow_hyphen_values = true)]
    pub knn_cutoff: Option<f32>,
    /// With K = C + 1 logits, let the ignore logit win the argmax
    #[arg(long)]
    pub predict_ignore: bool,
    /// Range images per model run [default: the model's fixed batch, else 1]
    #[arg(long, value_parser = count(1..=1024))]
    pub batch: Option<usize>,
    /// Most bytes the input and output tensors of one model run may take (suffixes K, M, G, T); a
    /// model whose fixed shapes need more is refused before any scan
    #[arg(long, value_name = "BYTES", default_value = "4G", value_parser = super::values::byte_size)]
    pub max_batch_bytes: u64,
    /// Most bytes ONNX Runtime's memory arena may hold while running the model (suffixes K, M, G,
    /// T); a run that asks for more fails, exit 2 naming the model
    #[arg(long, value_name = "BYTES", default_value = "8G", value_parser = super::values::byte_size)]
    pub max_run_bytes: u64,
    /// Longest one model run may take, in seconds (0 = no limit); ONNX Runtime is then stopped
    /// and eval exits 2 naming the model
    #[arg(long, value_name = "SECONDS", default_value_t = DEFAULT_RUN_TIMEOUT, value_parser = count(0..=86400))]
    pub run_timeout: usize,
    /// ONNX Runtime intra-op threads (0 = its default)
    #[arg(long, default_value_t = 0, value_parser = jobs())]
    pub threads: usize,
    /// Write the model's predictions as prediction files under DIR (the layout --predictions reads)
    #[arg(long, value_name = "DIR")]
    pub write_predictions: Option<PathBuf>,
    /// Replace the prediction files of a previous --write-predictions in DIR, and the eval.json of
    /// a previous --out (only those; anything else there is refused)
    #[arg(long)]
    pub overwrite: bool,
    /// Record the result in DIR/eval.json (the report without timings, the confusion matrices,
    /// the parameters); with --shard, DIR/eval.shard-I-of-N.json
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Score shard I of N of the selected scans (0-based; sorted by id, dealt round robin, as
    /// convert deals them), or `auto` (Slurm job array, Kubernetes Indexed Job); the N shards
    /// share one --out, joined by `lasermix merge DIR`
    #[arg(long, value_name = "I/N|auto", value_parser = shard, requires = "out")]
    pub shard: Option<lasermix::output::shard::Shard>,
    /// Add mIoU per range bin (0-10, 10-20, 20-30, 30-40, 40-50, > 50 m)
    #[arg(long)]
    pub by_distance: bool,
    /// Worker threads for reading, projecting and scoring (0 = one per core)
    #[arg(long, default_value_t = 0, value_parser = jobs())]
    pub jobs: usize,
    /// No progress bar and no table
    #[arg(long)]
    pub quiet: bool,
    /// Print the result as one JSON object
    #[arg(long)]
    pub json: bool,
}

impl EvalArgs {
    /// `--subset`, or its default: val; all where `--sequences` or `--list` narrows the scans, or
    /// where no scan of `ds` is in a standard subset. Recorded as resolved, so that shards run
    /// with it given and left out agree.
    pub fn subset_or_default(&self, ds: &lasermix::input::dataset::Dataset) -> SubsetArg {
        self.subset
            .unwrap_or(if self.select.narrowed() || !ds.has_standard_subsets() {
                SubsetArg::All
            } else {
                SubsetArg::Val
            })
    }
}
