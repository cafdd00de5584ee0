//! `pemlight info`: the adapter wgpu picks and the limits pemlight relies on.

use anyhow::Context;
use pemlight_gpu::context::{BackendChoice, ContextOptions, GpuContext};

#[derive(clap::Args, Debug)]
pub struct InfoArgs {
    /// Which graphics API to use.
    #[arg(long, value_enum, default_value_t = BackendArg::Any)]
    pub backend: BackendArg,
    /// Also write the report as JSON.
    #[arg(long, value_name = "OUT")]
    pub json: Option<std::path::PathBuf>,
}

/// `--backend` values.
#[derive(clap::ValueEnum, Clone, Copy, Debug)]
pub enum BackendArg {
    Any,
    Vulkan,
    Gl,
}

impl From<BackendArg> for BackendChoice {
    fn from(b: BackendArg) -> Self {
        match b {
            BackendArg::Any => BackendChoice::Any,
            BackendArg::Vulkan => BackendChoice::Vulkan,
            BackendArg::Gl => BackendChoice::Gl,
        }
    }
}

pub fn run(args: &InfoArgs) -> anyhow::Result<()> {
    if let Some(p) = &args.json {
        super::common::check_output_dir(p, "--json")?;
    }
    let opts = ContextOptions {
        backend: args.backend.into(),
    };
    let ctx = GpuContext::new(&opts).context("no GPU adapter for pemlight")?;
    println!("{}", ctx.info);
    if let Some(p) = &args.json {
        super::common::write_json(p, &serde_json::to_value(&ctx.info)?)?;
    }
    Ok(())
}
