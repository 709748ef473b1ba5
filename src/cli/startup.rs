//! Process set-up before the arguments are parsed. A model run (`eval --model`) makes the C
//! library back ONNX Runtime's working memory with transparent huge pages: ONNX Runtime allocates
//! it with `malloc`, and glibc does so only when told at process start
//! (`GLIBC_TUNABLES=glibc.malloc.hugetlb=1`), so the process starts itself again once with the
//! tunable added. Each 4 KiB page of the tens of MB that a model's first runs touch is otherwise
//! a page fault of its own; with the tunable the first two runs of the benchmark model cost about
//! 10 ms less each (docs/performance.md). Where THP is off, the tunable changes nothing.

/// The tunable added for a model run.
#[cfg_attr(not(all(target_os = "linux", target_env = "gnu")), allow(dead_code))]
const HUGE_PAGES: &str = "glibc.malloc.hugetlb=1";

/// Starts the process again with [`HUGE_PAGES`] when it runs a model and lacks the tunable; if
/// that cannot be done, carries on as it is.
pub fn tune() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    {
        use std::os::unix::process::CommandExt;
        let args: Vec<std::ffi::OsString> = std::env::args_os().collect();
        let runs_model = args.get(1).is_some_and(|a| a == "eval")
            && args[2..].iter().any(|a| {
                let a = a.to_string_lossy();
                a == "--model" || a.starts_with("--model=")
            });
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
