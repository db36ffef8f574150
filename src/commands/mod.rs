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
