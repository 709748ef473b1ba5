//! The thread pool lasermix's parallel work runs on. A DataLoader forks its workers after the
//! parent used the library, and a fork copies no thread: a pool made before the fork would wait
//! forever for its workers in the child. The pool is therefore owned per process: a call from a
//! process other than the one that made it makes a new one (the old one is left, never dropped:
//! its threads are the parent's). The slot is a lock-free pointer, so a fork taken while another
//! thread held a lock cannot leave the child waiting on it.

use std::ptr::null_mut;
use std::sync::atomic::{AtomicPtr, Ordering};

struct Owned {
    pid: u32,
    pool: rayon::ThreadPool,
}

static POOL: AtomicPtr<Owned> = AtomicPtr::new(null_mut());

/// Runs `f` on this process's pool: rayon's parallel iterators inside it use that pool.
pub fn install<R: Send>(f: impl FnOnce() -> R + Send) -> R {
    pool().install(f)
}

/// `LASERMIX_NUM_THREADS` read: None where unset, else the count, or what is wrong with it (a
/// whole number from 1 to [`lasermix::core::limits::MAX_THREADS`]).
pub fn env_threads() -> Option<Result<usize, String>> {
    let v = std::env::var("LASERMIX_NUM_THREADS").ok()?;
    let max = lasermix::core::limits::MAX_THREADS;
    Some(match v.trim().parse::<u64>() {
        Ok(n) if (1..=max).contains(&n) => Ok(n as usize),
        _ => Err(format!(
            "LASERMIX_NUM_THREADS={v:?}: give a whole number of threads from 1 to {max} (unset: \
             one per CPU)"
        )),
    })
}

/// The number of threads: `LASERMIX_NUM_THREADS` (checked when the module is imported), else
/// rayon's default (`RAYON_NUM_THREADS`, or one per CPU).
fn threads() -> usize {
    env_threads().and_then(Result::ok).unwrap_or(0)
}

fn pool() -> &'static rayon::ThreadPool {
    let pid = std::process::id();
    loop {
        let current = POOL.load(Ordering::Acquire);
        // SAFETY: a pointer stored in POOL comes from Box::into_raw and is never freed
        if let Some(owned) = unsafe { current.as_ref() } {
            if owned.pid == pid {
                return &owned.pool;
            }
        }
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads())
            .thread_name(|i| format!("lasermix-{i}"))
            .build()
            .expect("lasermix: cannot start a thread pool");
        let new = Box::into_raw(Box::new(Owned { pid, pool }));
        match POOL.compare_exchange(current, new, Ordering::AcqRel, Ordering::Acquire) {
            // SAFETY: just stored, never freed
            Ok(_) => return unsafe { &(*new).pool },
            // another thread of this process was first: its pool is used, this one dropped
            // SAFETY: `new` was not stored anywhere
            Err(_) => drop(unsafe { Box::from_raw(new) }),
        }
    }
}
