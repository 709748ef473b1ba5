//! Read-only file maps that survive the file shrinking under them. A page of a map past the file's
//! end raises SIGBUS when touched, which would kill the process; datasets are untrusted and may
//! change while a run reads them. Every map is registered here, and a SIGBUS handler replaces the
//! pages of a registered map from the faulting one to its end with zeros and marks the map; the
//! reader finishes, and [`Mapped::intact`] then turns the mark into an error naming the file. A
//! SIGBUS outside every registered map goes to the handler installed before (the default: the
//! process ends as it would have). Where every registry slot is taken, the file is read instead.

use crate::core::error::{Error, Result};
use std::path::Path;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

/// Maps registered at once: each rayon worker holds a few (a scan's points and labels).
const SLOTS: usize = 512;

struct Slot {
    /// the map's first byte (0: free)
    start: AtomicUsize,
    len: AtomicUsize,
    /// a page past the file's end was touched
    hit: AtomicBool,
}

#[allow(clippy::declare_interior_mutable_const)]
const FREE: Slot = Slot {
    start: AtomicUsize::new(0),
    len: AtomicUsize::new(0),
    hit: AtomicBool::new(false),
};
static REGISTRY: [Slot; SLOTS] = [FREE; SLOTS];
static INSTALL: std::sync::Once = std::sync::Once::new();
static INSTALLED: AtomicBool = AtomicBool::new(false);
static PAGE: AtomicUsize = AtomicUsize::new(4096);
/// the SIGBUS action before ours, restored for a fault that is not in a registered map
static mut PREVIOUS: std::mem::MaybeUninit<libc::sigaction> = std::mem::MaybeUninit::zeroed();

/// The bytes of a file: mapped (and registered), read where no slot was free, or none.
pub(crate) enum Mapped {
    Empty,
    Map {
        map: std::mem::ManuallyDrop<memmap2::Mmap>,
        slot: usize,
        len: u64,
    },
    Read(Vec<u8>),
}

impl std::ops::Deref for Mapped {
    type Target = [u8];
    fn deref(&self) -> &[u8] {
        match self {
            Mapped::Empty => &[],
            Mapped::Map { map, .. } => &map[..],
            Mapped::Read(v) => v,
        }
    }
}

impl Drop for Mapped {
    fn drop(&mut self) {
        if let Mapped::Map { map, slot, .. } = self {
            let s = &REGISTRY[*slot];
            s.start.store(0, Ordering::SeqCst);
            // SAFETY: dropped once, here; nothing reads the map after its owner is dropped
            unsafe { std::mem::ManuallyDrop::drop(map) };
            s.hit.store(false, Ordering::SeqCst);
            // the slot is free again once its map is gone
            s.len.store(0, Ordering::SeqCst);
        }
    }
}

impl Mapped {
    /// Whether every byte read was the file's: an error naming `path` where the file shrank while
    /// it was mapped (the bytes past its new end were read as zeros, so whatever was made of them
    /// is wrong). Call it once the bytes are used, before trusting what was made of them.
    pub(crate) fn intact(&self, path: &Path) -> Result<()> {
        match self {
            Mapped::Map { slot, len, .. } if REGISTRY[*slot].hit.load(Ordering::SeqCst) => {
                let now = std::fs::metadata(path)
                    .map(|m| format!("{} bytes now", m.len()))
                    .unwrap_or_else(|e| format!("now: {e}"));
                Err(Error::invalid(
                    path,
                    format!("the file shrank while it was read ({len} bytes when opened, {now}): it changed under this run; rerun once nothing writes it"),
                ))
            }
            _ => Ok(()),
        }
    }
}

/// Maps `len` bytes of `file` read-only (all pages at once with `populate`), registered with the
/// SIGBUS handler; read into memory instead where every registry slot is taken.
pub(crate) fn map(path: &Path, file: &std::fs::File, len: u64, populate: bool) -> Result<Mapped> {
    if len == 0 {
        return Ok(Mapped::Empty);
    }
    INSTALL.call_once(install);
    let size = usize::try_from(len).map_err(|_| Error::invalid(path, "too large to map"))?;
    // a slot is taken by setting its `len` from 0, and stays taken until the map is dropped
    let claim = |i: usize| {
        REGISTRY[i]
            .len
            .compare_exchange(0, usize::MAX, Ordering::SeqCst, Ordering::SeqCst)
            .is_ok()
    };
    let installed = INSTALLED.load(Ordering::SeqCst);
    let Some(slot) = installed.then(|| (0..SLOTS).find(|&i| claim(i))).flatten() else {
        return read(path, file, size);
    };
    let mut options = memmap2::MmapOptions::new();
    options.len(size);
    if populate {
        options.populate();
    }
    // SAFETY: the map is read-only, and a page past the file's end (the file shrank) is replaced
    // by zeros in the SIGBUS handler below, the map marked, so no read of it ends the process
    let map = match unsafe { options.map(file) } {
        Ok(m) => m,
        Err(e) => {
            REGISTRY[slot].len.store(0, Ordering::SeqCst);
            return Err(Error::io(path, e));
        }
    };
    let s = &REGISTRY[slot];
    s.hit.store(false, Ordering::SeqCst);
    s.len.store(size, Ordering::SeqCst);
    s.start.store(map.as_ptr() as usize, Ordering::SeqCst);
    Ok(Mapped::Map {
        map: std::mem::ManuallyDrop::new(map),
        slot,
        len,
    })
}

fn read(path: &Path, file: &std::fs::File, size: usize) -> Result<Mapped> {
    use std::io::Read;
    let mut v = Vec::new();
    v.try_reserve_exact(size)
        .map_err(|_| Error::invalid(path, format!("{size} bytes: no memory to read it")))?;
    file.take(size as u64)
        .read_to_end(&mut v)
        .map_err(|e| Error::io(path, e))?;
    Ok(Mapped::Read(v))
}

fn install() {
    // SAFETY: sysconf and sigaction with a zeroed action whose handler is `on_sigbus`; PREVIOUS
    // is written once, here, before the handler that reads it can run
    unsafe {
        let page = libc::sysconf(libc::_SC_PAGESIZE);
        if page > 0 {
            PAGE.store(page as usize, Ordering::SeqCst);
        }
        let mut action: libc::sigaction = std::mem::zeroed();
        action.sa_sigaction = on_sigbus as *const () as usize;
        action.sa_flags = libc::SA_SIGINFO | libc::SA_ONSTACK;
        libc::sigemptyset(&mut action.sa_mask);
        let previous = std::ptr::addr_of_mut!(PREVIOUS).cast::<libc::sigaction>();
        if libc::sigaction(libc::SIGBUS, &action, previous) == 0 {
            INSTALLED.store(true, Ordering::SeqCst);
        }
    }
}

extern "C" fn on_sigbus(_: libc::c_int, info: *mut libc::siginfo_t, _: *mut libc::c_void) {
    // SAFETY: the kernel passes a valid siginfo for SA_SIGINFO; only atomics, mmap and sigaction
    // are used here (system calls, safe in a signal handler)
    unsafe {
        let addr = (*info).si_addr() as usize;
        let page = PAGE.load(Ordering::SeqCst);
        for s in &REGISTRY {
            let start = s.start.load(Ordering::SeqCst);
            let len = s.len.load(Ordering::SeqCst);
            if start == 0 || addr < start || addr >= start.saturating_add(len) {
                continue;
            }
            // zeros from the faulting page to the map's end: every page after it is past the
            // file's end too
            let from = addr & !(page - 1);
            let end = start + len;
            let zeros = libc::mmap(
                from as *mut libc::c_void,
                end - from,
                libc::PROT_READ,
                libc::MAP_PRIVATE | libc::MAP_ANONYMOUS | libc::MAP_FIXED,
                -1,
                0,
            );
            if zeros != libc::MAP_FAILED {
                s.hit.store(true, Ordering::SeqCst);
                return;
            }
            break;
        }
        // not ours: the action before ours takes it when the access is retried
        let previous = std::ptr::addr_of!(PREVIOUS).cast::<libc::sigaction>();
        libc::sigaction(libc::SIGBUS, previous, std::ptr::null_mut());
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A file truncated while mapped: before, reading past its new end killed the process with
    /// SIGBUS; now the bytes read as zeros and `intact` names the file.
    #[test]
    fn a_file_truncated_while_mapped_is_an_error_not_a_signal() {
        let d = tempfile::tempdir().unwrap();
        let path = d.path().join("scan.bin");
        std::fs::write(&path, vec![0xAB; 1 << 20]).unwrap();
        for populate in [false, true] {
            std::fs::write(&path, vec![0xAB; 1 << 20]).unwrap();
            let (file, len) = super::super::open_regular(&path).unwrap();
            let m = map(&path, &file, len, populate).unwrap();
            assert!(matches!(m, Mapped::Map { .. }));
            assert_eq!(m[1000], 0xAB);
            m.intact(&path).unwrap();
            std::fs::OpenOptions::new()
                .write(true)
                .open(&path)
                .unwrap()
                .set_len(4096)
                .unwrap();
            assert_eq!(m[100], 0xAB, "the page before the new end is the file's");
            let sum: u64 = m.iter().map(|&b| b as u64).sum();
            assert_eq!(sum, 4096 * 0xAB, "past the end: zeros");
            let err = m.intact(&path).unwrap_err().to_string();
            assert!(
                err.contains("scan.bin")
                    && err.contains("shrank while it was read")
                    && err.contains("1048576 bytes when opened, 4096 bytes now"),
                "{err}"
            );
            drop(m);
        }
        // slots are given back: more maps than slots, one after another, are all maps
        for _ in 0..2 * SLOTS {
            let (file, len) = super::super::open_regular(&path).unwrap();
            let m = map(&path, &file, len, false).unwrap();
            assert!(matches!(m, Mapped::Map { .. }));
            m.intact(&path).unwrap();
        }
        // a fault outside every map still ends the process as before (not tested here: it would
        // end the test binary)
    }
}
