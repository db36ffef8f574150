//! `evr bench codec`: the RGB frame codecs.
use anyhow::Result;
use evr_core::shards::codec::bench_codecs;

/// Arguments of `evr bench codec`.
#[derive(clap::Args)]
pub struct Args {
    /// Frame width.
    #[arg(long, default_value_t = 800)]
    width: u32,
    /// Frame height.
    #[arg(long, default_value_t = 640)]
    height: u32,
    /// Repetitions per codec.
    #[arg(long, default_value_t = 30)]
    n: usize,
}

/// Runs the subcommand.
pub fn run(a: Args) -> Result<()> {
    let t = bench_codecs(a.width, a.height, a.n)?;
    for c in &t {
        tracing::info!("{:<28} {:>8.1} KB {:>8.2} ms", c.codec, c.kb, c.ms);
    }
    let size = [("width", a.width.into()), ("height", a.height.into())];
    super::print("codec", serde_json::json!({ "codecs": t }), &size)
}
