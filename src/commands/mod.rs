//! One module per subcommand, and the argument groups several of them share.
pub mod bench;
pub mod browse;
pub mod card;
pub mod eval;
pub mod generate;
pub mod house;
pub mod houses;
pub mod merge;
pub mod predict;
pub mod profiles;
pub mod render;
pub mod reproduce;
pub mod rollout;
pub mod stats;
pub mod train;
pub mod verify;
pub mod views;

use anyhow::Result;
use evr_generator::render::{Backend, RendererOptions};

/// The most render or worker threads a command starts: each holds a render device, so more
/// than this only exhausts memory (and 100,000 threads never start).
pub const MAX_WORKERS: usize = 256;

/// Parses `--workers`: 1 to [`MAX_WORKERS`], checked before any work starts.
pub fn workers(s: &str) -> std::result::Result<usize, String> {
    match s.parse::<usize>() {
        Ok(n) if (1..=MAX_WORKERS).contains(&n) => Ok(n),
        _ => Err(format!(
            "`{s}` is not a worker count within 1..={MAX_WORKERS}"
        )),
    }
}

/// Renderer selection shared by the commands that render.
#[derive(clap::Args, Clone)]
pub struct RenderArgs {
    /// Graphics backend: vulkan (lavapipe on CPU boxes), gl (EGL) or auto.
    #[arg(long, default_value = "vulkan")]
    pub backend: Backend,
    /// Only use an adapter whose name contains this (e.g. llvmpipe, NVIDIA).
    #[arg(long)]
    pub adapter: Option<String>,
}

impl RenderArgs {
    /// The options as asked.
    pub fn options(&self) -> Result<RendererOptions> {
        Ok(RendererOptions {
            backend: self.backend,
            adapter_filter: self.adapter.clone(),
        })
    }
}
