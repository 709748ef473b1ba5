//! The `lasermix` binary: parses arguments (the [`cli`] module, the one place that knows the
//! argument parser) and dispatches to the `lasermix` library.

mod cli;

// A retaining allocator: the per-scan buffers (hundreds of KiB each) would otherwise be mmap'd and
// page-faulted afresh for every scan, which costs more than the computation on some machines.
#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

fn main() {
    std::process::exit(cli::main());
}
