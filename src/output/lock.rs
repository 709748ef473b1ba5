//! The writers' locks of a cache (and of any output folder that shards share, e.g. `mix`'s OUT):
//! advisory locks (std's `File::try_lock`, `flock(2)` on Linux), released by the kernel when the
//! process ends however it ends, so a killed run never leaves a folder locked.
//!
//! - An unsharded writer (`convert`, `mix`, `stats`) holds `DIR/.lasermix.lock` exclusively.
//! - A `--shard I/N` run holds `DIR/.lasermix.lock` shared and `DIR/.lasermix.shard-I-of-N.lock`
//!   exclusively, so shards of one set share a folder, while an unsharded run and a shard (or the same
//!   shard twice) exclude each other. A shard also refuses while a shard of another count N is live
//!   (their items overlap).
//!
//! [`lock`] is `convert`'s; [`lock_as`] takes the same locks for another command ([`Writers`]
//! names it in the messages).
//!
//! Every command that writes a folder takes the same lock files, whatever the command (convert,
//! mix, split, synth, stats, eval, merge), before its first deletion or write in the folder, and
//! holds them to its last: two commands into one folder exclude each other as two runs of one do.
//!
//! The holder of an exclusive lock writes `lasermix COMMAND: pid P@HOST since TIME` into its lock
//! file after locking (and empties it when it ends), so that a refused writer can name it and its
//! command. Lock files stay in place: deleting a lock file would let two writers lock two
//! different files.

use crate::core::error::{Advice, Error, Result};
use std::fs::File;
use std::io::{Read, Seek, Write};
use std::path::{Path, PathBuf};

/// The unsharded lock file's name.
pub const LOCK_FILE: &str = ".lasermix.lock";

/// The lock file of shard `i` of `n`.
pub fn shard_lock_file(i: usize, n: usize) -> String {
    format!(".lasermix.shard-{i}-of-{n}.lock")
}

/// Whether `name` is one of lasermix's lock files (they hold no output).
pub fn is_lock_file(name: &str) -> bool {
    name == LOCK_FILE || parse_shard_lock(name).is_some()
}

fn parse_shard_lock(name: &str) -> Option<(usize, usize)> {
    let rest = name
        .strip_prefix(".lasermix.shard-")?
        .strip_suffix(".lock")?;
    let (i, n) = rest.split_once("-of-")?;
    Some((i.parse().ok()?, n.parse().ok()?))
}

/// Who takes a folder's locks, as a refused writer's message names them.
#[derive(Clone, Copy, Debug)]
pub struct Writers {
    /// the command (`convert`, `mix`)
    pub command: &'static str,
    /// what the folder is (`cache`, `output folder`)
    pub folder: &'static str,
    /// what two writers would do to each other
    pub harm: &'static str,
    /// whether the command runs as shards (`--shard I/N`), which may share the folder
    pub shards: bool,
}

/// `convert`'s writers of a cache.
pub const CONVERT: Writers = Writers {
    command: "convert",
    folder: "cache",
    harm: "would delete each other's scans",
    shards: true,
};

/// `mix`'s writers of an output folder (its shards share one).
pub const MIX: Writers = Writers {
    command: "mix",
    folder: "output folder",
    harm: "would overwrite each other's outputs",
    shards: true,
};

/// `stats`'s writers of an output folder.
pub const STATS: Writers = Writers {
    command: "stats",
    folder: "output folder",
    harm: "would mix the files of two measurements",
    shards: true,
};

/// `eval`'s writers of an `--out` folder (its shards share one).
pub const EVAL: Writers = Writers {
    command: "eval",
    folder: "output folder",
    harm: "would replace each other's records",
    shards: true,
};

/// `synth`'s writer of an output folder.
pub const SYNTH: Writers = Writers {
    command: "synth",
    folder: "output folder",
    harm: "would overwrite each other's scans",
    shards: false,
};

/// `split`'s writer of an output folder.
pub const SPLIT: Writers = Writers {
    command: "split",
    folder: "output folder",
    harm: "would mix the lists of two splits",
    shards: false,
};

/// `demo`'s writer of its working directory (the data and every output under it).
pub const DEMO: Writers = Writers {
    command: "demo",
    folder: "working directory",
    harm: "would replace each other's data and outputs",
    shards: false,
};

/// `merge`'s writer of a folder of shard outputs (exclusive: no shard runs while it merges).
pub const MERGE: Writers = Writers {
    command: "merge",
    folder: "folder",
    harm: "would join outputs that are still being written",
    shards: false,
};

/// `eval --write-predictions`' writers of a prediction folder.
pub const PREDICTIONS: Writers = Writers {
    command: "eval (prediction files)",
    folder: "prediction folder",
    harm: "would mix the prediction files of two runs",
    shards: false,
};

/// The locks a writer holds; released when dropped (or when the process dies).
pub struct CacheLock {
    /// the files locked (the lock lives as long as the open file)
    files: Vec<File>,
    /// the exclusively locked file whose content names this process
    own: Option<File>,
}

impl Drop for CacheLock {
    fn drop(&mut self) {
        if let Some(f) = &self.own {
            let _ = f.set_len(0);
        }
        self.files.clear();
    }
}

fn open(path: &Path) -> Result<File> {
    use std::os::unix::fs::OpenOptionsExt;
    // never truncated on open (that would erase the holder's name), never through a symlink
    std::fs::OpenOptions::new()
        .read(true)
        .write(true)
        .create(true)
        .truncate(false)
        .custom_flags(libc::O_NOFOLLOW)
        .open(path)
        .map_err(|e| Error::io(path, e))
}

/// Tries an exclusive (`shared == false`) or shared lock: Ok(true) locked, Ok(false) held by another.
fn try_lock(f: &File, path: &Path, shared: bool) -> Result<bool> {
    let r = if shared {
        f.try_lock_shared()
    } else {
        f.try_lock()
    };
    match r {
        Ok(()) => Ok(true),
        Err(std::fs::TryLockError::WouldBlock) => Ok(false),
        Err(std::fs::TryLockError::Error(e)) => Err(Error::io(path, e)),
    }
}

/// What a lock file says of its holder: its command (None where it has not written its name, or
/// wrote none) and the rest (`pid P@HOST since TIME`).
fn holder_of(path: &Path) -> (Option<String>, String) {
    let mut s = String::new();
    if let Ok(f) = File::open(path) {
        let _ = f.take(512).read_to_string(&mut s);
    }
    let s = crate::input::paths::printable(s.trim(), false).into_owned();
    if s.is_empty() {
        return (None, "a process that has not written its name yet".into());
    }
    match s.strip_prefix("lasermix ").and_then(|r| r.split_once(": ")) {
        Some((command, rest)) => (Some(command.to_string()), rest.to_string()),
        None => (
            None,
            format!("an unknown writer (its lock file says {s:?})"),
        ),
    }
}

/// What a lock file says of its holder, for a shard list: `lasermix COMMAND, pid …`.
fn holder(path: &Path) -> String {
    who(holder_of(path))
}

/// `lasermix COMMAND, pid …` of what [`holder_of`] read.
fn who((command, rest): (Option<String>, String)) -> String {
    match command {
        Some(c) => format!("lasermix {c}, {rest}"),
        None => rest,
    }
}

/// The live shard locks in `cache` (shard, count, holder), except shard `skip`.
fn live_shards(cache: &Path, skip: Option<(usize, usize)>) -> Vec<(usize, usize, String)> {
    let mut out = Vec::new();
    let Ok(rd) = std::fs::read_dir(cache) else {
        return out;
    };
    for e in rd.flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        let Some(s) = parse_shard_lock(&name) else {
            continue;
        };
        if Some(s) == skip {
            continue;
        }
        let path = e.path();
        let Ok(f) = open(&path) else { continue };
        // a lock we get is dropped at once: that shard is not running
        if let Ok(false) = try_lock(&f, &path, false) {
            out.push((s.0, s.1, holder(&path)));
        }
    }
    out.sort();
    out
}

/// A writer of a folder, as its lock file names it.
#[derive(Clone, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub struct Writer {
    /// `lasermix COMMAND, pid P@HOST since TIME`
    pub who: String,
    /// its command (`mix`, `convert`, …), where the lock file names one
    pub command: Option<String>,
    /// its lock file
    pub lock: PathBuf,
}

/// The writers of `dir` that stopped before they finished: a lock file that still names its
/// holder (a writer empties it when it ends, [`CacheLock`]'s drop) while no one holds it — a
/// run killed, or a machine lost. Nothing is created or written; a lock taken to look is a shared
/// one, dropped at once.
pub fn stopped_writers(dir: &Path) -> Vec<Writer> {
    writers(dir, false)
}

/// The writers that hold `dir`'s lock files now (an unsharded writer's, or a shard's), told as
/// [`stopped_writers`] tells the others.
pub fn live_writers(dir: &Path) -> Vec<Writer> {
    writers(dir, true)
}

fn writers(dir: &Path, live: bool) -> Vec<Writer> {
    let Ok(rd) = std::fs::read_dir(dir) else {
        return Vec::new();
    };
    let mut out = Vec::new();
    for e in rd.flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        if !is_lock_file(&name) {
            continue;
        }
        let path = e.path();
        let named = std::fs::symlink_metadata(&path).is_ok_and(|m| m.is_file() && m.len() > 0);
        let Ok(f) = File::open(&path) else { continue };
        // a writer holds its lock file exclusively: a shared lock is refused while it runs
        let held = matches!(try_lock(&f, &path, true), Ok(false));
        if (live && held) || (!live && named && !held) {
            let shard = parse_shard_lock(&name).map(|(i, n)| format!(" (shard {i}/{n})"));
            // the lock file read once, for its command and its words
            let (command, rest) = holder_of(&path);
            out.push(Writer {
                who: who((command.clone(), rest)) + shard.as_deref().unwrap_or(""),
                command,
                lock: path,
            });
        }
    }
    out.sort();
    out
}

/// The refusal of a writer of `dir` while the holder of `main_path` writes there unsharded
/// (`unsharded`: said where the refused one is a shard).
fn held(dir: &Path, w: &Writers, main_path: &Path, unsharded: bool) -> Error {
    let (command, who) = holder_of(main_path);
    refuse(
        dir,
        w,
        format!(
            "another lasermix {}{} is writing to this {}: {who} (lock {})",
            command.as_deref().unwrap_or("run"),
            if unsharded { " (unsharded)" } else { "" },
            w.folder,
            main_path.display()
        ),
    )
}

/// The refusal of an unsharded writer of `dir` while shards write there.
fn shards_hold(dir: &Path, w: &Writers, shards: &[(usize, usize, String)]) -> Error {
    let list: Vec<String> = shards
        .iter()
        .map(|(i, n, h)| format!("shard {i}/{n}: {h}"))
        .collect();
    refuse(
        dir,
        w,
        format!(
            "sharded lasermix runs are writing to this {} ({})",
            w.folder,
            list.join("; ")
        ),
    )
}

fn refuse(cache: &Path, w: &Writers, what: String) -> Error {
    Error::advised(
        cache,
        format!(
            "{what}; two writers of one {} {}, so this run stops",
            w.folder, w.harm
        ),
        if w.shards {
            Advice::WaitOrShard
        } else {
            Advice::WaitOrElsewhere
        },
    )
}

fn name_self(f: &mut File, path: &Path, command: &str) -> Result<()> {
    let host = hostname();
    let since = utc_now();
    let line = format!(
        "lasermix {command}: pid {}@{host} since {since}\n",
        std::process::id()
    );
    (|| {
        f.set_len(0)?;
        f.rewind()?;
        f.write_all(line.as_bytes())?;
        f.flush()
    })()
    .map_err(|e| Error::io(path, e))
}

/// Locks `cache` for an unsharded `convert` (`shard` None) or for shard (I, N); refuses, naming
/// the holder, when another writer holds a conflicting lock.
pub fn lock(cache: &Path, shard: Option<(usize, usize)>) -> Result<CacheLock> {
    lock_as(cache, shard, &CONVERT)
}

/// [`lock`] for the writers `w` of folder `dir`.
pub fn lock_as(cache: &Path, shard: Option<(usize, usize)>, w: &Writers) -> Result<CacheLock> {
    let main_path = cache.join(LOCK_FILE);
    let main = open(&main_path)?;
    match shard {
        None => {
            if !try_lock(&main, &main_path, false)? {
                let shards = live_shards(cache, None);
                if shards.is_empty() {
                    return Err(held(cache, w, &main_path, false));
                }
                return Err(shards_hold(cache, w, &shards));
            }
            let mut own = main;
            name_self(&mut own, &main_path, w.command)?;
            Ok(CacheLock {
                files: Vec::new(),
                own: Some(own),
            })
        }
        Some((i, n)) => {
            if !try_lock(&main, &main_path, true)? {
                return Err(held(cache, w, &main_path, true));
            }
            let shard_path = cache.join(shard_lock_file(i, n));
            let mut own = open(&shard_path)?;
            if !try_lock(&own, &shard_path, false)? {
                return Err(refuse(
                    cache,
                    w,
                    format!(
                        "shard {i}/{n} is already being written into this {}: {} (lock {})",
                        w.folder,
                        holder(&shard_path),
                        shard_path.display()
                    ),
                ));
            }
            let other: Vec<String> = live_shards(cache, Some((i, n)))
                .into_iter()
                .filter(|s| s.1 != n)
                .map(|(j, m, h)| format!("shard {j}/{m}: {h}"))
                .collect();
            if !other.is_empty() {
                return Err(refuse(
                    cache,
                    w,
                    format!(
                        "shards of another count are writing to this {}, and their items overlap shard {i}/{n}'s ({})",
                        w.folder,
                        other.join("; ")
                    ),
                ));
            }
            name_self(&mut own, &shard_path, w.command)?;
            Ok(CacheLock {
                files: vec![main],
                own: Some(own),
            })
        }
    }
}

/// Whether another writer holds `dir`'s locks now, told without creating or writing anything:
/// the refusal [`lock_as`] would give, or None. A command whose checks refuse a folder before it
/// locks it asks this first, so that a folder that is busy is refused naming its writer rather than
/// for what that writer is in the middle of writing.
pub fn busy(dir: &Path, w: &Writers) -> Option<Error> {
    use std::os::unix::fs::OpenOptionsExt;
    let main_path = dir.join(LOCK_FILE);
    let main = std::fs::OpenOptions::new()
        .read(true)
        .custom_flags(libc::O_NOFOLLOW)
        .open(&main_path)
        .ok()?;
    // a held exclusive lock refuses a shared one; shards hold it shared, and their own exclusively
    if let Ok(false) = try_lock(&main, &main_path, true) {
        return Some(held(dir, w, &main_path, false));
    }
    drop(main);
    let shards = live_shards(dir, None);
    (!shards.is_empty()).then(|| shards_hold(dir, w, &shards))
}

/// `result`, unless `dir` is busy ([`busy`]): then the refusal naming its writer.
pub fn unless_busy<T>(dir: &Path, w: &Writers, result: Result<T>) -> Result<T> {
    match result {
        Err(e) => Err(busy(dir, w).unwrap_or(e)),
        ok => ok,
    }
}

/// The paths of the lock files a writer of `shard` takes.
pub fn lock_paths(cache: &Path, shard: Option<(usize, usize)>) -> Vec<PathBuf> {
    let mut v = vec![cache.join(LOCK_FILE)];
    if let Some((i, n)) = shard {
        v.push(cache.join(shard_lock_file(i, n)));
    }
    v
}

fn hostname() -> String {
    let mut buf = [0u8; 256];
    // SAFETY: the buffer is valid for its length; gethostname writes at most that many bytes
    let r = unsafe { libc::gethostname(buf.as_mut_ptr().cast(), buf.len()) };
    if r != 0 {
        return "unknown-host".into();
    }
    let end = buf.iter().position(|&b| b == 0).unwrap_or(buf.len());
    String::from_utf8_lossy(&buf[..end]).into_owned()
}

/// The current time, `YYYY-MM-DDTHH:MM:SSZ`.
fn utc_now() -> String {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs() as i64)
        .unwrap_or(0);
    let (days, rem) = (secs.div_euclid(86400), secs.rem_euclid(86400));
    // civil from days (Howard Hinnant's algorithm)
    let z = days + 719468;
    let era = z.div_euclid(146097);
    let doe = z.rem_euclid(146097);
    let yoe = (doe - doe / 1460 + doe / 36524 - doe / 146096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!(
        "{y:04}-{m:02}-{d:02}T{:02}:{:02}:{:02}Z",
        rem / 3600,
        rem % 3600 / 60,
        rem % 60
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn writers_exclude_each_other_and_shards_share() {
        let t = tempfile::tempdir().unwrap();
        let c = t.path();
        let a = lock(c, None).unwrap();
        let e = lock(c, None).err().unwrap().to_string();
        assert!(e.contains(&format!("pid {}@", std::process::id())), "{e}");
        assert!(e.contains("another lasermix convert is writing"), "{e}");
        // another command into the same folder is refused, naming the holder's command
        let e = lock_as(c, None, &MIX).err().unwrap().to_string();
        assert!(e.contains("another lasermix convert is writing"), "{e}");
        assert!(lock(c, Some((0, 2))).is_err());
        drop(a);
        assert_eq!(std::fs::read(c.join(LOCK_FILE)).unwrap(), b"");
        let s0 = lock(c, Some((0, 2))).unwrap();
        let s1 = lock(c, Some((1, 2))).unwrap();
        let e = lock(c, Some((0, 2))).err().unwrap().to_string();
        assert!(e.contains("shard 0/2 is already"), "{e}");
        let e = lock(c, Some((0, 3))).err().unwrap().to_string();
        assert!(e.contains("another count"), "{e}");
        let e = lock(c, None).err().unwrap().to_string();
        assert!(
            e.contains("shard 0/2: lasermix convert, pid")
                && e.contains("shard 1/2: lasermix convert, pid"),
            "{e}"
        );
        drop((s0, s1));
        lock(c, None).unwrap();
    }

    #[test]
    fn utc_now_is_formatted() {
        let s = utc_now();
        assert_eq!(s.len(), 20, "{s}");
        assert!(s.starts_with("20") && s.ends_with('Z'), "{s}");
    }
}
