//! `evr bench …`: benchmarks whose last output line is one JSON object. Each subcommand (one
//! module here) parses its flags, calls its benchmark in the generator or the trainer and
//! prints the report.
mod codec;
mod data;
mod env;
mod flops;
mod generate;
mod houses;
mod loader;
mod render;
mod train;

use anyhow::Result;
use serde_json::Value;
use std::path::Path;

/// Arguments of `evr bench`.
#[derive(clap::Args)]
pub struct Args {
    #[command(subcommand)]
    what: What,
}

#[derive(clap::Subcommand)]
enum What {
    /// Synthesise every house of a profile with its navigation grid, then time shortest-path
    /// queries from spawn-like poses (3–6 m from a target, facing it).
    Houses(houses::Args),
    /// RGB frame codecs (JPEG encoders, PNG, decoders) on a textured test frame.
    Codec(codec::Args),
    /// End-to-end generation (spawns, renders, JPEG, RLE, Parquet) of the first houses of each
    /// split of a profile with proportional quotas, each split projected to its full size.
    Generate(generate::Args),
    /// The perception loader: decoded frames/s and episodes/s, training steps on preloaded
    /// batches against steps through the loader, and pyarrow + Pillow on the same shards.
    Loader(loader::Args),
    /// One stage-1 optimiser step at a micro-batch: seconds, frames/s, peak memory; with
    /// --budget-gb, the plan: the largest micro-batch whose step fits (each size measured in a
    /// fresh process).
    Train(train::Args),
    /// The stage-2 environment: episodes stepped together with live rendering, perception and
    /// policy inference (random weights), timed per part.
    Env(env::Args),
    /// `evr reproduce`'s perception work counted from the layer shapes (MACs per frame, frames
    /// per step) and projected to a sustained GPU throughput.
    Flops(flops::Args),
    /// Render spawn-like views of generated houses at the profile's size: RGB + ids + depth
    /// read back, plus the target's amodal mask on the canvas.
    Render(render::Args),
}

impl Args {
    /// The profile and render workers of the benchmarks that render on several workers.
    pub fn render_workers(&self) -> Option<(&str, usize)> {
        match &self.what {
            What::Generate(a) => Some(a.render_workers()),
            What::Render(a) => Some(a.render_workers()),
            _ => None,
        }
    }
}

/// Runs the subcommand.
pub fn run(a: Args, manifests: &Path) -> Result<()> {
    if BUILD == "dev" {
        tracing::warn!(
            "a dev build: compare these numbers only with other dev builds' (docs/benchmarks.md \
             measures `cargo run --release`)"
        );
    }
    match a.what {
        What::Houses(a) => houses::run(a, manifests),
        What::Codec(a) => codec::run(a),
        What::Generate(a) => generate::run(a, manifests),
        What::Loader(a) => loader::run(a, manifests),
        What::Train(a) => train::run(a, manifests),
        What::Env(a) => env::run(a, manifests),
        What::Flops(a) => flops::run(a, manifests),
        What::Render(a) => render::run(a, manifests),
    }
}

/// The build the numbers come from: `release` (what `scripts/reproduce.sh` and the documented
/// numbers use) or `dev` (debug assertions on; the workspace's own code at opt-level 1 unless
/// `CARGO_PROFILE_DEV_OPT_LEVEL` raises it, which generation pays 12–20 % for).
const BUILD: &str = if cfg!(debug_assertions) {
    "dev"
} else {
    "release"
};

/// Prints `report` (a serialised report struct) as one JSON line, with `"bench": name`, the
/// build and the `extra` keys added.
fn print(name: &str, report: Value, extra: &[(&str, Value)]) -> Result<()> {
    let mut v = report;
    v["bench"] = name.into();
    v["build"] = BUILD.into();
    for (k, x) in extra {
        v[*k] = x.clone();
    }
    println!("{v}");
    Ok(())
}
