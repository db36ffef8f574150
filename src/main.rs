//! `evr`: the one command-line entry point of the EVR benchmark toolkit.
use anyhow::Result;
use clap::{Parser, Subcommand};
use std::path::PathBuf;

mod commands;
mod pipeline;
mod progress;

const VERSION: &str = concat!(env!("CARGO_PKG_VERSION"), " (", env!("EVR_GIT_HASH"), ")");

/// Embodied Visual Recognition benchmark: regenerate the dataset, train and evaluate the models.
#[derive(Parser)]
#[command(name = "evr", version = VERSION, about, long_about = None)]
struct Cli {
    /// Folder holding profiles/ and houses/ (default: ./manifests or $EVR_MANIFESTS).
    #[arg(long, global = true)]
    manifests: Option<PathBuf>,
    /// Log filter (tracing syntax, e.g. `info`, `evr_generator=debug`); $RUST_LOG also works.
    #[arg(long, global = true, default_value = "info")]
    log: String,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// List the profiles and validate each (or show one as JSON).
    Profiles(commands::profiles::Args),
    /// Look at one house: spec JSON, top-down map (with a shortest path), glTF export.
    House(commands::house::Args),
    /// Synthesise all houses of a profile and print per-split statistics and quota capacity.
    Houses(commands::houses::Args),
    /// Render one pose of a house (PNG: RGB, ids, depth, masks) or an episode contact sheet.
    Render(commands::render::Args),
    /// Regenerate a profile's dataset into sharded Parquet (resumable; --shard K/N).
    Generate(commands::generate::Args),
    /// Render stage 0's data: frames of the training houses with per-pixel classes and depth.
    Views(commands::views::Args),
    /// Check a dataset: checksums, schema version, row counts, every row's invariants.
    Verify(commands::verify::Args),
    /// The appendix category table of a dataset (Markdown, LaTeX, JSON).
    Stats(commands::stats::Args),
    /// Join the manifests of --shard K/N runs into one dataset.json.
    Merge(commands::merge::Args),
    /// Train: the perception (stage 1 on passive or shortest paths, stage 3 on active paths) or
    /// the policy (stage 2, REINFORCE against the live renderer).
    Train(commands::train::Args),
    /// Render a trained policy's paths for every instance of a split into active-path shards.
    Rollout(commands::rollout::Args),
    /// Run a trained perception model over a split and write its predictions table.
    Predict(commands::predict::Args),
    /// Score predictions tables against the ground truth: Table 1, the controls, the figures.
    Eval(commands::eval::Args),
    /// Write a dataset's card (README.md in the Hugging Face dataset-card form) from its manifest.
    Card(commands::card::Args),
    /// A static site to look at a dataset's instances, paths and (with --run) each model's predictions.
    Browse(commands::browse::Args),
    /// The whole benchmark on a profile: generate, train (stages 1–3), roll out, predict, Table 1.
    Reproduce(commands::reproduce::Args),
    /// Benchmarks (last output line is one JSON object).
    Bench(commands::bench::Args),
}

fn main() {
    ensure_runtime_dir();
    let cli = Cli::parse();
    init_logging(&cli.log);
    if !evr_trainer::device::keep_freed_memory() {
        // Only slower: big tensors then come on fresh pages that the kernel zeroes.
        tracing::warn!("glibc did not take the allocator settings (mallopt)");
    }
    let manifests = cli
        .manifests
        .clone()
        .unwrap_or_else(evr_core::profile::default_manifests_dir);
    let renders = match &cli.command {
        Command::Generate(a) => Some(a.render_workers()),
        Command::Views(a) => Some(a.render_workers()),
        Command::Reproduce(a) => Some(a.render_workers()),
        Command::Bench(a) => a.render_workers(),
        _ => None,
    };
    if let Some((profile, workers)) = renders {
        set_raster_threads(profile, workers, &manifests);
    }
    let result: Result<()> = match cli.command {
        Command::Profiles(a) => commands::profiles::run(a, &manifests),
        Command::House(a) => commands::house::run(a, &manifests),
        Command::Houses(a) => commands::houses::run(a, &manifests),
        Command::Bench(a) => commands::bench::run(a, &manifests),
        Command::Render(a) => commands::render::run(a, &manifests),
        Command::Generate(a) => commands::generate::run(a, &manifests),
        Command::Views(a) => commands::views::run(a, &manifests),
        Command::Verify(a) => commands::verify::run(a),
        Command::Stats(a) => commands::stats::run(a),
        Command::Merge(a) => commands::merge::run(a),
        Command::Train(a) => commands::train::run(a, &manifests),
        Command::Rollout(a) => commands::rollout::run(a),
        Command::Predict(a) => commands::predict::run(a),
        Command::Eval(a) => commands::eval::run(a),
        Command::Card(a) => commands::card::run(a),
        Command::Browse(a) => commands::browse::run(a, &manifests),
        Command::Reproduce(a) => commands::reproduce::run(a, &manifests),
    };
    if let Err(e) = result {
        eprintln!("error: {}", one_line(&e));
        std::process::exit(1);
    }
}

/// The cause chain on one line; a cause whose text its error already shows (thiserror's
/// `{path}: {source}`) is not repeated.
fn one_line(e: &anyhow::Error) -> String {
    let mut line = String::new();
    for cause in e.chain() {
        let text = cause.to_string();
        if line.contains(&text) {
            continue;
        }
        if !line.is_empty() {
            line.push_str(": ");
        }
        line.push_str(&text);
    }
    line
}

/// The Vulkan loader and Mesa complain (`XDG_RUNTIME_DIR is invalid or not set`) on headless
/// boxes without a session; a private directory under /tmp silences that without changing
/// rendering.
fn ensure_runtime_dir() {
    let valid = std::env::var_os("XDG_RUNTIME_DIR")
        .map(std::path::PathBuf::from)
        .is_some_and(|p| p.is_dir());
    if valid {
        return;
    }
    #[cfg(unix)]
    {
        use std::os::unix::fs::{DirBuilderExt, MetadataExt};
        let uid = std::fs::metadata("/proc/self")
            .map(|m| m.uid())
            .unwrap_or(0);
        let dir = std::env::temp_dir().join(format!("evr-xdg-{uid}"));
        let made = std::fs::DirBuilder::new()
            .recursive(true)
            .mode(0o700)
            .create(&dir);
        if made.is_ok() {
            // SAFETY: called first thing in main, before any thread is spawned.
            unsafe { std::env::set_var("XDG_RUNTIME_DIR", &dir) };
        }
    }
}

/// Starts lavapipe without rasteriser threads of its own when every core runs a render worker
/// on small frames (`evr_generator::render::lavapipe`); an `LP_NUM_THREADS` already set wins.
fn set_raster_threads(profile: &str, workers: usize, manifests: &std::path::Path) {
    use evr_generator::render::lavapipe::{LP_NUM_THREADS, raster_threads};
    if std::env::var_os(LP_NUM_THREADS).is_some() {
        return;
    }
    // A profile that does not resolve is the command's error to report.
    let Ok(p) = evr_core::profile::Profile::resolve(profile, manifests) else {
        return;
    };
    let cores = evr_generator::dataset::all_cores();
    if let Some(n) = raster_threads(&p.camera, workers, cores) {
        tracing::debug!("{LP_NUM_THREADS}={n}: {workers} render workers on {cores} cores");
        // SAFETY: before the command runs, so before any thread is spawned (nothing else reads
        // the environment concurrently).
        unsafe { std::env::set_var(LP_NUM_THREADS, n.to_string()) };
    }
}

fn init_logging(filter: &str) {
    use std::io::IsTerminal;
    use tracing_subscriber::EnvFilter;
    let f = EnvFilter::try_from_default_env().unwrap_or_else(|_| EnvFilter::new(filter));
    tracing_subscriber::fmt()
        .with_env_filter(f)
        .with_ansi(std::io::stderr().is_terminal())
        .with_writer(std::io::stderr)
        .with_target(false)
        .compact()
        .init();
}
