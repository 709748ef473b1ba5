//! Helpers shared by the integration tests: where the real data are, the binary, tiny generated datasets.
#![allow(dead_code)]

pub mod ort;
pub mod predictions;

use std::path::{Path, PathBuf};

/// `../shared/data` next to the repository, or None (the caller skips with a message).
pub fn shared(rel: &str) -> Option<PathBuf> {
    let p = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../shared/data")
        .join(rel);
    if p.exists() {
        Some(p)
    } else {
        skip(
            Need::Data,
            &format!(
                "{} is absent (real sample data not available here)",
                p.display()
            ),
        );
        None
    }
}

/// What a check needs that a machine may lack. `LASERMIX_REQUIRE` (comma-separated names, or
/// `all`) lists those that must be there: a check that would skip for one of them fails instead
/// (`.ci/run` requires them all).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Need {
    /// the real sample files in `../shared/data`
    Data,
    /// python3 itself
    Python,
    /// numpy in the tests' Python
    Numpy,
    /// the onnxruntime Python package (its libonnxruntime.so)
    Onnxruntime,
    /// the onnx Python package (scripts/make-models)
    Onnx,
    /// the nuScenes devkit
    Devkit,
    /// semantic-kitti-api (PyPI `semantic-kitti-api`, its `auxiliary` package)
    SemanticKittiApi,
    /// mmdet3d's files (PyPI `mmdet3d`, installed without its dependencies)
    Mmdet3d,
    /// a local Slurm (scripts/slurm/local-cluster installs it with apt-get)
    Slurm,
}

impl Need {
    pub fn name(self) -> &'static str {
        match self {
            Need::Data => "data",
            Need::Python => "python",
            Need::Numpy => "numpy",
            Need::Onnxruntime => "onnxruntime",
            Need::Onnx => "onnx",
            Need::Devkit => "devkit",
            Need::SemanticKittiApi => "semantic-kitti-api",
            Need::Mmdet3d => "mmdet3d",
            Need::Slurm => "slurm",
        }
    }
    /// Whether `LASERMIX_REQUIRE` names this need (or `all`).
    pub fn required(self) -> bool {
        std::env::var("LASERMIX_REQUIRE").is_ok_and(|v| {
            v.split(',')
                .map(str::trim)
                .any(|w| w == "all" || w == self.name())
        })
    }
}

/// Says why a test skips, as `SKIP [need]: why`, on the real stderr: libtest captures `eprintln!`
/// of passing tests, but not writes to the stderr handle, so the message shows in CI logs (and
/// scripts/test counts them by need). Where `LASERMIX_REQUIRE` names the need, the test fails.
pub fn skip(need: Need, why: &str) {
    use std::io::Write;
    let line = format!("SKIP [{}]: {why}", need.name());
    if need.required() {
        panic!(
            "{line} -- but LASERMIX_REQUIRE={} requires it",
            std::env::var("LASERMIX_REQUIRE").unwrap_or_default()
        );
    }
    let _ = writeln!(std::io::stderr(), "{line}");
}

/// A measured fact a test reports (counts the reader should see in CI logs), on the real stderr.
pub fn note(what: &str) {
    use std::io::Write;
    let _ = writeln!(std::io::stderr(), "NOTE: {what}");
}

/// Whether the tests' Python (see [`python`]) imports numpy.
pub fn has_numpy() -> bool {
    python_imports("numpy")
}

/// Whether the tests' Python (see [`python`]) imports `module`.
pub fn python_imports(module: &str) -> bool {
    std::process::Command::new(python())
        .args(["-c", &format!("import {module}")])
        .output()
        .is_ok_and(|o| o.status.success())
}

/// [`has_numpy`], and where it is false a `SKIP [numpy]` line saying what does not run.
pub fn numpy_or_skip(what_does_not_run: &str) -> bool {
    let ok = has_numpy();
    if !ok {
        skip(
            Need::Numpy,
            &format!("python3 with numpy is absent; {what_does_not_run}"),
        );
    }
    ok
}

#[macro_export]
macro_rules! shared_or_skip {
    ($rel:expr) => {
        match common::shared($rel) {
            Some(p) => p,
            None => return,
        }
    };
}

/// The Python the tests cross-check with: the project's virtual environment (`.venv`, which
/// `scripts/test` makes and fills with numpy), else `python3` on the PATH.
pub fn python() -> PathBuf {
    let venv = Path::new(env!("CARGO_MANIFEST_DIR")).join(".venv/bin/python3");
    if venv.is_file() {
        venv
    } else {
        PathBuf::from("python3")
    }
}

pub fn fixture(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("fixtures")
        .join(rel)
}

pub fn lasermix() -> assert_cmd::Command {
    assert_cmd::Command::cargo_bin("lasermix").expect("binary built")
}

/// Runs the binary; returns (exit code, stdout, stderr).
pub fn run(args: &[&str]) -> (i32, String, String) {
    let out = lasermix().args(args).output().expect("runs");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

pub fn json(args: &[&str]) -> serde_json::Value {
    let (code, out, err) = run(args);
    assert_eq!(code, 0, "lasermix {args:?} failed: {err}");
    serde_json::from_str(&out).unwrap_or_else(|e| panic!("not JSON ({e}): {out}"))
}

/// Generates a synthetic dataset into a fresh temporary directory.
pub fn synth(
    kind: lasermix::core::kind::Kind,
    sequences: usize,
    scans: usize,
    columns: Option<usize>,
    seed: u64,
) -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    let opts = lasermix::synth::SynthOptions {
        kind,
        sequences,
        scans_per_sequence: scans,
        seed,
        columns,
    };
    lasermix::synth::write::generate(dir.path(), &opts, &|| {}).unwrap();
    dir
}

/// Copies a directory tree.
pub fn copy_tree(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        let t = to.join(e.file_name());
        if e.file_type().unwrap().is_dir() {
            copy_tree(&e.path(), &t);
        } else {
            std::fs::copy(e.path(), &t).unwrap();
        }
    }
}

/// Every file under `dir` (relative path -> bytes), for byte-identity comparisons.
pub fn tree_bytes(dir: &Path) -> std::collections::BTreeMap<String, Vec<u8>> {
    let mut out = std::collections::BTreeMap::new();
    fn walk(base: &Path, d: &Path, out: &mut std::collections::BTreeMap<String, Vec<u8>>) {
        for e in std::fs::read_dir(d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                walk(base, &p, out);
            } else {
                out.insert(
                    p.strip_prefix(base).unwrap().display().to_string(),
                    std::fs::read(&p).unwrap(),
                );
            }
        }
    }
    walk(dir, dir, &mut out);
    out
}

/// The cases a property test runs: `PROPTEST_CASES`, or `default`.
pub fn proptest_cases(default: u32) -> u32 {
    std::env::var("PROPTEST_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

pub fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// What a run under limits ended with.
#[derive(Debug)]
pub struct Limited {
    /// exit code; None when the process was killed (by the timeout or a signal)
    pub code: Option<i32>,
    pub stdout: String,
    pub stderr: String,
    pub seconds: f64,
}

/// The memory limit of crafted-input tests: 512 MiB of address space (`ulimit -v`).
pub const LIMIT_KIB: u64 = 512 * 1024;
/// The time limit of crafted-input tests.
pub const LIMIT_SECONDS: u64 = 5;

/// Runs the binary on crafted input under its own limits: `ulimit -v` of [`LIMIT_KIB`] (an
/// allocation past it fails, and the process aborts) and a wall-clock timeout of
/// [`LIMIT_SECONDS`] (then it is killed). Asserts that it ended by itself, in time, without a
/// signal (no abort, no panic exit 101), and returns what it printed.
pub fn run_limited(args: &[&str]) -> Limited {
    let bin = assert_cmd::cargo::cargo_bin("lasermix");
    let start = std::time::Instant::now();
    let out = assert_cmd::Command::new("sh")
        .arg("-c")
        .arg(format!("ulimit -v {LIMIT_KIB} && exec \"$0\" \"$@\""))
        .arg(&bin)
        .args(args)
        .timeout(std::time::Duration::from_secs(LIMIT_SECONDS))
        .output()
        .expect("runs");
    let l = Limited {
        code: out.status.code(),
        stdout: String::from_utf8_lossy(&out.stdout).into_owned(),
        stderr: String::from_utf8_lossy(&out.stderr).into_owned(),
        seconds: start.elapsed().as_secs_f64(),
    };
    assert!(
        l.code.is_some() && l.seconds < LIMIT_SECONDS as f64,
        "lasermix {args:?} did not end by itself within {LIMIT_SECONDS} s and {LIMIT_KIB} KiB: {l:?}"
    );
    assert_ne!(
        l.code,
        Some(101),
        "lasermix {args:?} panicked: {}",
        l.stderr
    );
    l
}

/// [`run_limited`], asserting a clean failure with `code` whose message contains `needle`.
pub fn fails_limited(args: &[&str], code: i32, needle: &str) -> Limited {
    let l = run_limited(args);
    assert_eq!(l.code, Some(code), "lasermix {args:?}: {l:?}");
    assert!(
        l.stderr.contains(needle),
        "lasermix {args:?}: stderr does not say {needle:?}: {}",
        l.stderr
    );
    l
}

/// The raw header and data bytes of an `.npy` file, to inspect exactly what the writer wrote (the
/// library reads arrays back through `cache::reader`).
pub fn npy_raw(path: &Path) -> (lasermix::input::formats::npy::Header, Vec<u8>) {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let h = lasermix::input::formats::npy::parse_header(path, &bytes).unwrap();
    let data = bytes[h.data_offset..].to_vec();
    (h, data)
}

/// What the devkit's `from nuscenes import NuScenes` needs beforehand. The devkit imports opencv and
/// scikit-learn at module level but uses them only to render; where they are not installed
/// (scripts/test leaves them out, as heavy), empty modules stand in for them, so that any use of
/// them fails loudly.
pub const DEVKIT_STUBS: &str = r#"
import importlib, sys, types
for name in ("cv2", "sklearn", "sklearn.metrics"):
    try:
        importlib.import_module(name)
    except ImportError:
        sys.modules[name] = types.ModuleType(name)
sys.modules["sklearn"].metrics = sys.modules["sklearn.metrics"]
"#;

/// The peak resident set of `lasermix ARGS`, in KiB, from the Python standard library's
/// `getrusage(RUSAGE_CHILDREN)` of a Python process whose only child it is; None without Python.
pub fn peak_rss_kib(args: &[&str]) -> Option<u64> {
    let bin = assert_cmd::cargo::cargo_bin("lasermix");
    let script = "import resource, subprocess, sys\n\
                  r = subprocess.run(sys.argv[1:], stdout=subprocess.DEVNULL)\n\
                  assert r.returncode == 0, r.returncode\n\
                  print(resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss)";
    let out = std::process::Command::new(python())
        .arg("-c")
        .arg(script)
        .arg(&bin)
        .args(args)
        .output()
        .ok()?;
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).trim().parse().ok()
}

/// Runs a Python script with `args`; its stdout parsed as JSON.
pub fn python_json(script: &str, args: &[&str]) -> serde_json::Value {
    let out = std::process::Command::new(python())
        .arg("-c")
        .arg(script)
        .args(args)
        .output()
        .expect("python runs");
    assert!(
        out.status.success(),
        "python failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("python printed JSON")
}
