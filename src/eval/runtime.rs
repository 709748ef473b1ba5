//! Finding and loading ONNX Runtime at run time (`ort` with `load-dynamic`): the library named by
//! `ORT_DYLIB_PATH`, else the `capi/libonnxruntime.so*` of the `onnxruntime` Python package (the
//! Python of `$VIRTUAL_ENV`, then of `./.venv` — the project's own environment, which scripts/test
//! makes, in the current folder — then `python3`, is asked where the package is — except that an
//! environment holding the package in its one `lib/python*/site-packages`, with no `PYTHONPATH`
//! to put another first, is read without starting Python: the answer Python would give, 30 ms
//! sooner), else `libonnxruntime.so` on the system library path. Absent, the error says how to
//! install it.

use crate::core::error::{Error, Result};
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

/// How to get ONNX Runtime, for error messages.
pub const INSTALL_HINT: &str = "install it with `pip install onnxruntime` (lasermix finds the Python package of the active virtual environment, of ./.venv — which scripts/test makes — or of python3), or set ORT_DYLIB_PATH to a libonnxruntime.so";

/// Where the library was found, and how.
#[derive(Clone, Debug)]
pub struct Found {
    /// the ONNX Runtime shared library: a file, or the bare name `dlopen` finds on the system path
    pub path: PathBuf,
    /// `ORT_DYLIB_PATH`, `python package (…)`, or `system library path`
    pub how: String,
}

/// The `libonnxruntime.so*` in the `capi/` folder of the `onnxruntime` package `python` imports.
fn from_python(python: &Path) -> Option<PathBuf> {
    let out = std::process::Command::new(python)
        .args([
            "-c",
            // the package's folder without importing it (an import takes most of a second)
            "import importlib.util as u; s = u.find_spec('onnxruntime'); print(s.submodule_search_locations[0])",
        ])
        .stderr(std::process::Stdio::null())
        .output()
        .ok()?;
    if !out.status.success() {
        return None;
    }
    library_in(&PathBuf::from(String::from_utf8_lossy(&out.stdout).trim()).join("capi"))
}

/// The first (by name) `libonnxruntime.so*` of `dir`.
fn library_in(dir: &Path) -> Option<PathBuf> {
    let mut libs: Vec<PathBuf> = std::fs::read_dir(dir)
        .ok()?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.file_name()
                .and_then(|n| n.to_str())
                .is_some_and(|n| n.starts_with("libonnxruntime.so"))
        })
        .collect();
    libs.sort();
    libs.into_iter().next()
}

/// The library of the `onnxruntime` package in the virtual environment `venv`, read from its
/// folders where that is what its Python would find: no `PYTHONPATH` (whose entries come before
/// site-packages), one `lib/python*/site-packages` holding the package. None: ask Python.
fn from_venv(venv: &Path) -> Option<PathBuf> {
    if std::env::var_os("PYTHONPATH").is_some_and(|p| !p.is_empty()) {
        return None;
    }
    let found: Vec<PathBuf> = std::fs::read_dir(venv.join("lib"))
        .ok()?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.file_name()
                .and_then(|n| n.to_str())
                .is_some_and(|n| n.starts_with("python"))
        })
        .map(|p| p.join("site-packages/onnxruntime"))
        .filter(|p| p.join("__init__.py").is_file())
        .collect();
    match found.as_slice() {
        [one] => library_in(&one.join("capi")),
        _ => None,
    }
}

/// Finds the library (without loading it).
pub fn find() -> Result<Found> {
    if let Some(p) = std::env::var_os("ORT_DYLIB_PATH").filter(|p| !p.is_empty()) {
        let path = PathBuf::from(p);
        if !path.is_file() {
            return Err(Error::Runtime {
                message: format!(
                    "ORT_DYLIB_PATH names {}, which is not a file; {INSTALL_HINT}",
                    path.display()
                ),
            });
        }
        return Ok(Found {
            path,
            how: "ORT_DYLIB_PATH".into(),
        });
    }
    let mut pythons: Vec<PathBuf> = Vec::new();
    // the active virtual environment, then the project's own `.venv` in the current folder (what
    // scripts/test makes), active or not
    let venvs = std::env::var_os("VIRTUAL_ENV")
        .filter(|v| !v.is_empty())
        .map(PathBuf::from)
        .into_iter()
        .chain(
            std::env::current_dir()
                .ok()
                .map(|d| d.join(".venv"))
                .filter(|v| v.join("bin/python3").exists()),
        );
    for venv in venvs {
        let py = venv.join("bin/python3");
        if let Some(path) = from_venv(&venv) {
            return Ok(Found {
                path,
                how: format!("the onnxruntime Python package of {}", py.display()),
            });
        }
        pythons.push(py);
    }
    pythons.push("python3".into());
    for py in pythons {
        if let Some(path) = from_python(&py) {
            return Ok(Found {
                path,
                how: format!("the onnxruntime Python package of {}", py.display()),
            });
        }
    }
    // the system path: dlopen searches it for the bare name
    let name = format!(
        "{}onnxruntime{}",
        std::env::consts::DLL_PREFIX,
        std::env::consts::DLL_SUFFIX
    );
    // SAFETY: loading a shared library runs its initialisers; ONNX Runtime's are benign, and the
    // handle is dropped at once (this only asks whether the system has it)
    let ok = unsafe { libloading_probe(&name) };
    if ok {
        return Ok(Found {
            path: name.into(),
            how: "the system library path".into(),
        });
    }
    Err(Error::Runtime {
        message: format!(
            "ONNX Runtime not found (no ORT_DYLIB_PATH, no onnxruntime Python package, no {name} on the system library path); {INSTALL_HINT}"
        ),
    })
}

/// Whether `dlopen(name)` succeeds.
unsafe fn libloading_probe(name: &str) -> bool {
    let Ok(c) = std::ffi::CString::new(name) else {
        return false;
    };
    let h = libc::dlopen(c.as_ptr(), libc::RTLD_NOW | libc::RTLD_LOCAL);
    if h.is_null() {
        return false;
    }
    libc::dlclose(h);
    true
}

static ENV: OnceLock<std::result::Result<(ort::environment::Environment, Found), String>> =
    OnceLock::new();

/// The process's ONNX Runtime environment, loaded once from [`find`]'s library.
pub fn environment() -> Result<(&'static ort::environment::Environment, &'static Found)> {
    let r = ENV.get_or_init(|| {
        let found = find().map_err(|e| e.to_string())?;
        let builder = ort::init_from(&found.path).map_err(|e| {
            format!(
                "cannot load ONNX Runtime from {} ({}): {e}; {INSTALL_HINT}",
                found.path.display(),
                found.how
            )
        })?;
        let env = builder
            .with_name("lasermix")
            .build()
            .map_err(|e| format!("ONNX Runtime: {e}"))?;
        // lasermix reports every failure itself, naming the model; ONNX Runtime's own log would
        // print each one a second time
        env.set_log_level(ort::logging::LogLevel::Fatal);
        Ok((env, found))
    });
    match r {
        Ok((env, found)) => Ok((env, found)),
        Err(message) => Err(Error::Runtime {
            message: message.clone(),
        }),
    }
}

static ARENA: OnceLock<std::result::Result<u64, String>> = OnceLock::new();

/// Caps the bytes ONNX Runtime's CPU memory arena may hold at `bytes`, for the process: every
/// session [`super::model::Opened::open`] makes allocates from this arena, so a model whose run asks
/// for more (an `Expand` or `ConstantOfShape` of a crafted size) fails that run with an error
/// instead of taking the memory or aborting the process. Set once: a later call with another cap
/// is an error, the same cap is a no-op.
pub fn cap_arena(bytes: u64) -> Result<()> {
    let (env, _) = environment()?;
    let r = ARENA.get_or_init(|| register_arena(env, bytes).map(|()| bytes));
    match r {
        Ok(b) if *b == bytes => Ok(()),
        Ok(b) => Err(Error::Runtime {
            message: format!("ONNX Runtime's memory arena is already capped at {b} bytes in this process; it cannot be capped again at {bytes}"),
        }),
        Err(message) => Err(Error::Runtime {
            message: message.clone(),
        }),
    }
}

/// The cap [`cap_arena`] set, if any.
pub fn arena_cap() -> Option<u64> {
    ARENA.get().and_then(|r| r.as_ref().ok().copied())
}

/// An `OrtStatus` as a result (its message, then the status released).
fn status(s: ort::sys::OrtStatusPtr) -> std::result::Result<(), String> {
    if s.0.is_null() {
        return Ok(());
    }
    let api = ort::api();
    // SAFETY: a non-null status ONNX Runtime returned; its message lives until it is released
    let message = unsafe {
        let text = std::ffi::CStr::from_ptr((api.GetErrorMessage)(s.0))
            .to_string_lossy()
            .into_owned();
        (api.ReleaseStatus)(s.0);
        text
    };
    Err(format!("ONNX Runtime: {message}"))
}

/// Registers a CPU arena allocator of at most `bytes`, growing by what is asked, with the
/// environment (the C API's `CreateAndRegisterAllocator`, which `ort` does not wrap).
fn register_arena(
    env: &ort::environment::Environment,
    bytes: u64,
) -> std::result::Result<(), String> {
    use ort::sys::{OrtAllocatorType, OrtMemType};
    use ort::AsPointer;
    let api = ort::api();
    let keys = [c"max_mem".as_ptr(), c"arena_extend_strategy".as_ptr()];
    // kSameAsRequested (1): the arena grows by each request, never past max_mem
    let values = [usize::try_from(bytes).unwrap_or(usize::MAX), 1usize];
    let mut cfg = std::ptr::null_mut();
    let mut info = std::ptr::null_mut();
    // SAFETY: the keys and values arrays outlive the calls and hold `keys.len()` entries; each
    // out-pointer is written by a successful call and released below exactly once
    unsafe {
        status((api.CreateArenaCfgV2)(
            keys.as_ptr(),
            values.as_ptr(),
            keys.len(),
            &mut cfg,
        ))?;
        let made = status((api.CreateCpuMemoryInfo)(
            OrtAllocatorType::OrtArenaAllocator,
            OrtMemType::OrtMemTypeDefault,
            &mut info,
        ));
        let registered = made.and_then(|()| {
            status((api.CreateAndRegisterAllocator)(
                env.ptr().cast_mut(),
                info,
                cfg,
            ))
        });
        if !info.is_null() {
            (api.ReleaseMemoryInfo)(info);
        }
        (api.ReleaseArenaCfg)(cfg);
        registered
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_virtual_environment_is_read_without_python_where_that_is_what_python_finds() {
        let venv = tempfile::tempdir().unwrap();
        assert_eq!(from_venv(venv.path()), None, "no lib folder");
        let pkg = venv.path().join("lib/python3.11/site-packages/onnxruntime");
        std::fs::create_dir_all(pkg.join("capi")).unwrap();
        std::fs::write(pkg.join("capi/libonnxruntime.so.1.32.0"), b"").unwrap();
        std::fs::write(pkg.join("capi/libonnxruntime_providers_shared.so"), b"").unwrap();
        assert_eq!(
            from_venv(venv.path()),
            None,
            "no __init__.py: not the package"
        );
        std::fs::write(pkg.join("__init__.py"), b"").unwrap();
        if std::env::var_os("PYTHONPATH").is_some_and(|p| !p.is_empty()) {
            assert_eq!(from_venv(venv.path()), None, "PYTHONPATH: Python decides");
            return;
        }
        assert_eq!(
            from_venv(venv.path()),
            Some(pkg.join("capi/libonnxruntime.so.1.32.0"))
        );
        // two Pythons' site-packages holding the package: which one is the venv's is Python's say
        let other = venv.path().join("lib/python3.12/site-packages/onnxruntime");
        std::fs::create_dir_all(&other).unwrap();
        std::fs::write(other.join("__init__.py"), b"").unwrap();
        assert_eq!(from_venv(venv.path()), None);
    }
}
