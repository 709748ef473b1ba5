//! `lasermix._native`: the library for Python. Each module binds one part of it: [`dataset`]
//! (reading datasets), [`project`] (range images and cylinder cells), [`mixing`] (LaserMix and its
//! baselines), [`range_mix`] (their range-view forms on cached images), [`cache`] (convert's cache, memory-mapped), [`confusion`] (benchmark scoring). The
//! Python package `lasermix` (python/lasermix/) re-exports them with type stubs, and adds the
//! mmdet3d transforms.
//!
//! Every call releases the GIL while the library works, and runs its parallel work on
//! [`pool`]'s thread pool, which a forked child makes again.

// `arrays::with_ints!` instantiates one body for each of numpy's integer types: a conversion
// that is fallible for i64 is infallible (or the identity) for u8
#![allow(clippy::useless_conversion, clippy::unnecessary_fallible_conversions)]

use pyo3::prelude::*;

mod arrays;
mod cache;
mod confusion;
mod dataset;
mod errors;
mod keys;
mod mixing;
mod pool;
mod project;
mod range_mix;

// The CLI's allocator: a call's buffers (a scan's columns, an output's rows) come from memory it
// keeps, where the system allocator maps and faults in fresh pages for each one.
#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    // a thread count that cannot be is refused at import, not taken for the default
    if let Some(Err(e)) = pool::env_threads() {
        return Err(pyo3::exceptions::PyValueError::new_err(e));
    }
    errors::register(m)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    dataset::register(m)?;
    project::register(m)?;
    mixing::register(m)?;
    range_mix::register(m)?;
    cache::register(m)?;
    confusion::register(m)?;
    Ok(())
}
