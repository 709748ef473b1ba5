//! ONNX Runtime for the tests that run models: the `onnxruntime` Python package of
//! `common::python()` (scripts/test installs it into .venv), found by lasermix as a user's
//! activated environment would be, through `$VIRTUAL_ENV`.

use std::path::{Path, PathBuf};

/// Whether `common::python()` imports `module`.
pub fn python_has(module: &str) -> bool {
    super::python_imports(module)
}

/// The virtual environment that has onnxruntime (empty: python3 on the PATH has it), or None
/// after printing SKIP.
pub fn venv() -> Option<PathBuf> {
    if !python_has("onnxruntime") {
        super::skip(
            super::Need::Onnxruntime,
            "the onnxruntime Python package is not installed (scripts/test installs it)",
        );
        return None;
    }
    let py = super::python();
    let venv = py.parent().and_then(Path::parent).map(Path::to_path_buf);
    match venv {
        Some(v) if v.join("bin/python3").is_file() => Some(v),
        // python3 on the PATH has it: lasermix asks python3 itself
        _ => Some(PathBuf::new()),
    }
}

/// The lasermix binary with `args`, finding ONNX Runtime in `venv` (not `ORT_DYLIB_PATH`).
pub fn command(venv: &Path, args: &[&str]) -> assert_cmd::Command {
    let mut cmd = super::lasermix();
    cmd.args(args).env_remove("ORT_DYLIB_PATH");
    if !venv.as_os_str().is_empty() {
        cmd.env("VIRTUAL_ENV", venv);
    }
    cmd
}

/// [`command`] run: its exit code, stdout and stderr.
pub fn run(venv: &Path, args: &[&str]) -> (i32, String, String) {
    let out = command(venv, args).output().expect("runs");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}
