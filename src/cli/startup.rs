//! Process set-up before the arguments are parsed. A model run (`eval --model`) makes the C
//! library back ONNX Runtime's working memory with transparent huge pages: ONNX Runtime allocates
//! it with `malloc`, and glibc does so only when told at process start
//! (`GLIBC_TUNABLES=glibc.malloc.hugetlb=1`), so the process starts itself again once with the
//! tunable added. Each 4 KiB page of the tens of MB that a model's first runs touch is otherwise
//! a page fault of its own; with the tunable the first two runs of the benchmark model cost about
//! 10 ms less each (docs/performance.md). Where THP is off, the tunable changes nothing.
//!
//! Scoring prediction files (`eval --predictions`) is the opposite case: a short command with
//! small per-thread buffers, for which a transparent huge page, zeroed whole (2 MiB) at its first
//! touch, costs more than it saves (a third of scoring one scan). Its process keeps to 4 KiB pages
//! (`PR_SET_THP_DISABLE`), set before the Rust runtime and the allocator touch any memory: from
//! the C library's start-up list (`.init_array`), whose functions glibc calls with the program's
//! arguments.

/// The tunable added for a model run.
#[cfg_attr(not(all(target_os = "linux", target_env = "gnu")), allow(dead_code))]
const HUGE_PAGES: &str = "glibc.malloc.hugetlb=1";

/// Starts the process again with [`HUGE_PAGES`] when it runs a model and lacks the tunable; if
/// that cannot be done, carries on as it is.
pub fn tune() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    {
        use std::os::unix::ffi::OsStrExt;
        use std::os::unix::process::CommandExt;
        let args: Vec<std::ffi::OsString> = std::env::args_os().collect();
        let runs_model = eval_with(args.iter().map(|a| a.as_bytes()), b"--model");
        let tunables = std::env::var("GLIBC_TUNABLES").unwrap_or_default();
        if !runs_model || tunables.contains("glibc.malloc.hugetlb") {
            return;
        }
        let tunables = if tunables.is_empty() {
            HUGE_PAGES.to_string()
        } else {
            format!("{tunables}:{HUGE_PAGES}")
        };
        // returns only when the new start failed
        let _ = std::process::Command::new("/proc/self/exe")
            .arg0(&args[0])
            .args(&args[1..])
            .env("GLIBC_TUNABLES", tunables)
            .exec();
    }
}

/// Whether the arguments `args` (the program's, its name first) run `eval` with option `flag`
/// (`--flag V` or `--flag=V`).
fn eval_with<'a>(mut args: impl Iterator<Item = &'a [u8]>, flag: &[u8]) -> bool {
    let _program = args.next();
    args.next() == Some(b"eval")
        && args.any(|a| a == flag || a.strip_prefix(flag).is_some_and(|v| v.starts_with(b"=")))
}

#[cfg(all(target_os = "linux", target_env = "gnu"))]
#[used]
#[link_section = ".init_array"]
static SMALL_PAGES: extern "C" fn(libc::c_int, *const *const libc::c_char) = small_pages;

/// Called by glibc before `main` with the program's arguments (no allocation here: the
/// allocator has not started).
#[cfg(all(target_os = "linux", target_env = "gnu"))]
extern "C" fn small_pages(argc: libc::c_int, argv: *const *const libc::c_char) {
    if argv.is_null() || argc < 2 {
        return;
    }
    // SAFETY: glibc passes argc and the NUL-terminated argv of the program to .init_array
    // functions; each argv[i] for i < argc is a valid C string
    let arg = |i: usize| unsafe { std::ffi::CStr::from_ptr(*argv.add(i)) }.to_bytes();
    if eval_with((0..argc as usize).map(arg), b"--predictions") {
        // SAFETY: PR_SET_THP_DISABLE takes plain integers and changes only how memory is paged
        unsafe {
            libc::prctl(libc::PR_SET_THP_DISABLE, 1, 0, 0, 0);
        }
    }
}

/// The message a user sees when they interrupt a run (Ctrl-C: SIGINT) or a scheduler stops it
/// (SIGTERM): every output is written to a temporary name and renamed when whole, so no output is
/// left half-written; the temporary files of the outputs in flight stay until the rerun.
const INTERRUPTED: &[u8] = b"\nlasermix: interrupted; no output was left half-written (the temporary files of those in flight, .NAME.*.lasermix.tmp, may remain; they are never read as outputs, and the rerun removes them): rerun the same command to finish (convert resumes where it stopped; mix, split, synth, stats and eval need --overwrite)\n";

/// Says so when the run is interrupted or stopped ([`INTERRUPTED`]), then ends it with the
/// signal's conventional status (130 for SIGINT, 143 for SIGTERM), as the default action would.
pub fn on_interrupt() {
    extern "C" fn interrupted(sig: libc::c_int) {
        // SAFETY: write(2) and _exit(2) are async-signal-safe; the buffer is static
        unsafe {
            libc::write(2, INTERRUPTED.as_ptr().cast(), INTERRUPTED.len());
            libc::_exit(128 + sig);
        }
    }
    for sig in [libc::SIGINT, libc::SIGTERM] {
        // SAFETY: installs a handler that only calls async-signal-safe functions
        unsafe {
            libc::signal(sig, interrupted as *const () as libc::sighandler_t);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::eval_with;

    #[test]
    fn only_eval_with_prediction_files_keeps_to_small_pages() {
        let t = |a: &[&str]| eval_with(a.iter().map(|s| s.as_bytes()), b"--predictions");
        assert!(t(&["lasermix", "eval", "D", "--predictions", "P"]));
        assert!(t(&["lasermix", "eval", "D", "--predictions=P"]));
        assert!(!t(&["lasermix", "eval", "D", "--model", "m.onnx"]));
        assert!(!t(&["lasermix", "stats", "D", "--predictions", "P"]));
        assert!(!t(&["lasermix"]));
    }
}
