//! The `lasermix` binary: parses arguments and dispatches to `lasermix::cli`.

fn main() {
    std::process::exit(lasermix::cli::main());
}
