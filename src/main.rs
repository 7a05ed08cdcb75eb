//! The `neolung` command line: every subcommand is a thin layer over the library.
#![warn(missing_docs)]
#![cfg_attr(
    not(test),
    deny(
        clippy::unwrap_used,
        clippy::expect_used,
        clippy::panic,
        clippy::indexing_slicing
    )
)]

mod cli;

fn main() {
    std::process::exit(cli::main());
}
