//! The `irsbot` command line: a thin layer over the library (see `irsbot --help`).
fn main() -> std::process::ExitCode {
    irsbot::cli::main()
}
