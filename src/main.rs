//! The `lasermix` binary: parses arguments (the [`cli`] module, the one place that knows the
//! argument parser) and dispatches to the `lasermix` library.

mod cli;

// A retaining allocator: the per-scan buffers (hundreds of KiB each) would otherwise be mmap'd and
// page-faulted afresh for every scan, which costs more than the computation on some machines.
#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

fn main() {
    cli::startup::tune();
    cli::startup::on_interrupt();
    let code = cli::main();
    // Rust's own output flushed, the process ends without the C++ static destructors of ONNX
    // Runtime (some milliseconds after a model run); every file lasermix writes is closed and
    // renamed before the command returns
    use std::io::Write;
    let _ = std::io::stdout().flush();
    let _ = std::io::stderr().flush();
    // SAFETY: ends the process; nothing runs after it
    unsafe { libc::_exit(code) }
}
