//! The `bimanus` binary: the command line of [`bimanus::cli`].

use std::process::ExitCode;

fn main() -> ExitCode {
    ExitCode::from(bimanus::cli::main_with_args(std::env::args_os()))
}
