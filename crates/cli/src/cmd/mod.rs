//! One module per subcommand; each exposes its `clap::Args` struct and `run`.

pub mod common;
pub mod info;
pub mod lights;
