//! The command line: argument structs per subcommand (one file each), one printer for all output,
//! and the exit code policy — 0 all done, 1 some scans failed or a check found problems, 2 the
//! command could not run at all. With `--json`, stdout holds one JSON document whatever happens:
//! the command's summary (with the `warnings` and `failures` printed on stderr), or, when the
//! command could not run, `{"error": "...", "exit": 2}`.

mod advice;
mod args;
mod convert;
mod demo;
mod eval;
mod eval_args;
mod eval_out;
mod eval_settings;
mod info;
mod info_cache;
mod merge;
mod mix;
mod parse;
mod select;
mod split;
pub mod startup;
mod stats;
mod stats_out;
mod synth;
mod values;

pub use args::DatasetArgs;

use clap::{Parser, Subcommand};
use indicatif::{ProgressBar, ProgressStyle};
use std::io::IsTerminal;

#[derive(Parser, Debug)]
#[command(
    name = "lasermix",
    version,
    about = "Prepare LiDAR segmentation datasets for semi-supervised training (LaserMix)"
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Subcommand, Debug)]
pub enum Command {
    /// Describe a dataset: scans, points, labels, inclination, beams, problems
    Info(info::InfoArgs),
    /// Cache range images and cylindrical voxel grids as .npy files
    Convert(convert::ConvertArgs),
    /// Join the outputs of the shards of a job array (found by their file names) into one
    Merge(merge::MergeArgs),
    /// Materialise LaserMix pairs and the mixing baselines
    Mix(mix::MixArgs),
    /// Semi-supervised splits: uniform, sequential, check, import
    #[command(subcommand)]
    Split(split::SplitCommand),
    /// Per-area class distribution, range-view heatmaps and the entropy of a partition (merge: join shards)
    Stats(stats::StatsArgs),
    /// Generate a synthetic dataset in the layout of SemanticKITTI, ScribbleKITTI or nuScenes, or
    /// MCAP recordings of a sensor preset
    Synth(synth::SynthArgs),
    /// Generate a small dataset and run the pipeline on it
    Demo(demo::DemoArgs),
    /// Score an ONNX model or prediction files under a benchmark's rules
    Eval(eval_args::EvalArgs),
}

/// The outcome of a subcommand, mapped to the exit code.
pub enum Outcome {
    Ok,
    /// the command ran, but some items failed or a check did not pass
    Partial,
}

impl Outcome {
    /// A merge exits as the unsharded run would have: 1 when the shards' runs failed some items
    /// (they are listed), 0 when none failed.
    pub fn of(none_failed: bool) -> Outcome {
        if none_failed {
            Outcome::Ok
        } else {
            Outcome::Partial
        }
    }
}

impl Command {
    /// Whether the command was asked for JSON on stdout.
    fn json(&self) -> bool {
        match self {
            Command::Info(a) => a.json,
            Command::Convert(a) => a.json,
            Command::Merge(a) => a.json,
            Command::Mix(a) => a.json,
            Command::Split(s) => s.json(),
            Command::Synth(a) => a.json,
            Command::Eval(a) => a.json,
            Command::Stats(a) => match &a.command {
                Some(stats::StatsCommand::Merge(m)) => m.rest.iter().any(|r| r == "--json"),
                None => a.json,
            },
            Command::Demo(_) => false,
        }
    }
}

/// Whether `--json` is among the arguments (before a `--`), for errors of the parser itself.
fn json_in_args(args: &[std::ffi::OsString]) -> bool {
    args.iter()
        .skip(1)
        .take_while(|a| *a != "--")
        .any(|a| a == "--json")
}

pub fn main() -> i32 {
    let args = parse::global_flags_last(std::env::args_os().collect());
    let cli = match parse::parse(&args) {
        Ok(c) => c,
        Err(e) => {
            // --help and --version are not failures; a usage error is printed by clap as usual,
            // and as a JSON error object too when --json was given, with clap's whole message
            // (what was wrong, the tip, the usage line)
            if e.use_stderr() && json_in_args(&args) {
                let text = e.render().to_string();
                let text = text.trim_end();
                let msg = text.strip_prefix("error: ").unwrap_or(text).to_string();
                let _ = e.print();
                json_error(&msg, e.exit_code());
                return e.exit_code();
            }
            e.exit()
        }
    };
    let json = cli.command.json();
    let result = match cli.command {
        Command::Info(a) => info::run(a),
        Command::Convert(a) => convert::run(a),
        Command::Merge(a) => merge::run(a),
        Command::Mix(a) => mix::run(a),
        Command::Split(a) => split::run(a),
        Command::Stats(a) => stats::run(a),
        Command::Synth(a) => synth::run(a),
        Command::Demo(a) => demo::run(a),
        Command::Eval(a) => eval::run(a),
    };
    match result {
        Ok(Outcome::Ok) if !SOME_FAILED.load(std::sync::atomic::Ordering::Relaxed) => 0,
        Ok(_) => 1,
        Err(e) => {
            let msg = lasermix::input::paths::printable(&report(&e), false).into_owned();
            err_line(&format!("error: {msg}"));
            if json {
                json_error(&msg, 2);
            }
            2
        }
    }
}

/// `{"error": MSG, "exit": CODE, "warnings": [...], "failures": [...]}` on stdout, unless the
/// command already printed its JSON document (stdout holds one document).
fn json_error(msg: &str, code: i32) {
    if JSON_EMITTED.load(std::sync::atomic::Ordering::Relaxed) {
        return;
    }
    let mut v = serde_json::json!({"error": msg, "exit": code});
    with_diagnostics(&mut v);
    if let Ok(text) = serde_json::to_string_pretty(&v) {
        out_line(&text);
    }
}

/// Set once a JSON document went to stdout.
static JSON_EMITTED: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

/// Every warning printed on stderr, in order, for the JSON document.
static WARNINGS: std::sync::Mutex<Vec<String>> = std::sync::Mutex::new(Vec::new());

/// Every per-item failure printed on stderr (`{"item": ..., "error": ...}`), for the JSON document.
static FAILURES: std::sync::Mutex<Vec<serde_json::Value>> = std::sync::Mutex::new(Vec::new());

/// Prints a warning on stderr and keeps it for the JSON document (see [`Printer::warn`]).
pub fn warning(s: &str) {
    let s = lasermix::input::paths::printable(s, false).into_owned();
    err_line(&format!("warning: {s}"));
    WARNINGS.lock().unwrap_or_else(|e| e.into_inner()).push(s);
}

/// Prints the failure of one item (a scan, a pair, a recording) on stderr, once, and keeps it for
/// the JSON document's `failures`.
pub fn failure(item: &str, error: &str) {
    let (item, error) = (
        lasermix::input::paths::printable(item, false).into_owned(),
        lasermix::input::paths::printable(error, false).into_owned(),
    );
    err_line(&format!("error: {item}: {error}"));
    FAILURES
        .lock()
        .unwrap_or_else(|e| e.into_inner())
        .push(serde_json::json!({"item": item, "error": error}));
}

/// Adds `warnings` and `failures` (those printed so far) to a JSON object.
fn with_diagnostics(v: &mut serde_json::Value) {
    if let Some(o) = v.as_object_mut() {
        let w = WARNINGS.lock().unwrap_or_else(|e| e.into_inner()).clone();
        let f = FAILURES.lock().unwrap_or_else(|e| e.into_inner()).clone();
        o.entry("warnings").or_insert(serde_json::json!(w));
        o.entry("failures").or_insert(serde_json::Value::Array(f));
    }
}

/// Set when part of the input failed before the command's own work (a recording that could not
/// be listed): the command runs on the rest and exits 1.
static SOME_FAILED: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

pub fn mark_failed() {
    SOME_FAILED.store(true, std::sync::atomic::Ordering::Relaxed);
}

/// An error and its causes on one line, each once: a library error prints its cause
/// (`path: No such file or directory`) and does not expose it as a source again.
fn report(e: &anyhow::Error) -> String {
    match advice::advice_in(e) {
        Some(a) => format!("{e:#}; {a}"),
        None => format!("{e:#}"),
    }
}

/// Set once stdout's reader has gone: nothing more is written there.
static STDOUT_GONE: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

/// Writes one line to stdout. When the reader has gone (`lasermix … --json | head`), the rest of
/// stdout is dropped and the command goes on to its end, so its files are whole and its exit code
/// says what happened (`set -o pipefail` sees a failure), where `println!` would panic.
fn out_line(s: &str) {
    use std::io::Write;
    if STDOUT_GONE.load(std::sync::atomic::Ordering::Relaxed) {
        return;
    }
    let mut stdout = std::io::stdout().lock();
    if let Err(e) = writeln!(stdout, "{s}").and_then(|_| stdout.flush()) {
        if e.kind() == std::io::ErrorKind::BrokenPipe {
            STDOUT_GONE.store(true, std::sync::atomic::Ordering::Relaxed);
            return;
        }
        err_line(&format!("error: cannot write to stdout: {e}"));
        std::process::exit(2);
    }
}

/// Writes one line to stderr. A stderr that is gone (`2>&1 | head`) is ignored: the command goes
/// on, and its exit code still tells (`eprintln!` would panic).
fn err_line(s: &str) {
    use std::io::Write;
    let _ = writeln!(std::io::stderr().lock(), "{s}");
}

/// All output goes through here: human text on stdout, or one JSON document with `--json`.
pub struct Printer {
    pub json: bool,
    pub quiet: bool,
}

impl Printer {
    pub fn line(&self, s: impl AsRef<str>) {
        if !self.json && !self.quiet {
            out_line(&lasermix::input::paths::printable(s.as_ref(), true));
        }
    }
    /// The command's JSON document (with `--json`): an object gets the `warnings` and `failures`
    /// printed so far on stderr.
    pub fn emit_json(&self, v: &impl serde::Serialize) -> anyhow::Result<()> {
        if self.json {
            let mut v = serde_json::to_value(v)?;
            with_diagnostics(&mut v);
            out_line(&serde_json::to_string_pretty(&v)?);
            JSON_EMITTED.store(true, std::sync::atomic::Ordering::Relaxed);
        }
        Ok(())
    }
    /// A warning: always on stderr, and in the JSON document's `warnings`.
    pub fn warn(&self, s: impl AsRef<str>) {
        warning(s.as_ref());
    }
    /// The failure of one item (`scan 00/000001`, `pair 3`): always on stderr, once, and in the
    /// JSON document's `failures`.
    pub fn fail(&self, item: impl AsRef<str>, error: impl std::fmt::Display) {
        failure(item.as_ref(), &error.to_string());
    }
    /// [`Printer::fail`] for a library error, with its advice.
    pub fn fail_error(&self, item: impl AsRef<str>, error: &lasermix::Error) {
        failure(item.as_ref(), &advice::explain(error));
    }
    /// A progress bar with rate and ETA on a terminal; hidden otherwise or when quiet.
    pub fn progress(&self, len: usize, what: &str) -> ProgressBar {
        if self.quiet || !std::io::stderr().is_terminal() {
            return ProgressBar::hidden();
        }
        let pb = ProgressBar::new(len as u64);
        pb.set_style(
            ProgressStyle::with_template("{msg:>10} [{bar:40}] {pos}/{len} {per_sec} ETA {eta}")
                .unwrap_or_else(|_| ProgressStyle::default_bar())
                .progress_chars("=> "),
        );
        pb.set_message(what.to_string());
        pb
    }
}

/// A rayon pool of `jobs` threads (0 = one per core).
pub fn pool(jobs: usize) -> anyhow::Result<rayon::ThreadPool> {
    Ok(rayon::ThreadPoolBuilder::new().num_threads(jobs).build()?)
}
