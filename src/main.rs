//! The `lasermix` binary: parses arguments and dispatches to `lasermix::cli`.

// A retaining allocator: the per-scan buffers (hundreds of KiB each) would otherwise be mmap'd and
// page-faulted afresh for every scan, which costs more than the computation on some machines.
#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

fn main() {
    std::process::exit(lasermix::cli::main());
}
