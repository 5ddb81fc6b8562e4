//! The `irsbot` command line: a thin layer over the library (see `irsbot --help`). Flags
//! (clap), terminal progress, the signal handler and exit codes live here and nowhere else.
mod cli;

fn main() -> std::process::ExitCode {
    cli::main()
}
