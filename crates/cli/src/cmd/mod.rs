//! One module per subcommand; each exposes its `clap::Args` struct and `run`.

pub mod bench;
pub mod common;
pub mod compare;
pub mod eval;
pub mod info;
pub mod lights;
pub mod lobes;
pub mod reference;
pub mod render;
pub mod view;
