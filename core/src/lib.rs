//! The EVR benchmark's shared types and its storage layer, used by every other crate: the
//! generator writes with them, the trainer and the evaluator read with them. It has no renderer
//! and no world, so reading a dataset never compiles wgpu.
//!
//! - [`categories`], [`actions`], [`pose`], [`camera`]: the shared definitions, defined once here.
//! - [`bbox`], [`mask`], [`canvas`]: the one pixel box, binary mask (IoUs, COCO RLE) and the
//!   image ↔ amodal-canvas geometry, used by the renderer, the shards, the metrics and the reward.
//! - [`profile`]: the validated profile (seed, splits, image sizes, quotas, …).
//! - [`dense`]: the views of stage 0 (the backbone's pretraining on dense labels): their config
//!   and houses.
//! - [`score`]: the per-prediction metrics (spec §8), used by the evaluator, the trainer's
//!   validation and the policy's reward.
//! - [`rng`]: the seeded random streams every random choice flows from.
//! - [`shards`]: the dataset's storage layer (Parquet shards, COCO RLE masks, manifest, reader,
//!   verifier).
//! - [`run`]: a training run's directory and its metrics log (written by the trainer, read by
//!   `evr reproduce` and the evaluator's curves).
//! - [`view`]: which episodes (passive, shortest, random, active paths) and frames a model reads.
//! - [`progress`]: the progress-report trait long library calls take.
//! - [`queue`]: a work queue of long jobs on a few threads, started in list order (or when the
//!   jobs they wait for have finished).

pub mod actions;
pub mod bbox;
pub mod camera;
pub mod canvas;
pub mod categories;
pub mod dense;
pub mod error;
pub mod mask;
pub mod out_dir;
pub mod pose;
pub mod profile;
pub mod progress;
pub mod queue;
pub mod rng;
pub mod run;
pub mod score;
pub mod shards;
pub mod view;

pub use error::{Error, Result};

/// Version of the generator (the workspace's version), recorded in every dataset manifest and
/// Parquet footer.
pub const GENERATOR_VERSION: &str = env!("CARGO_PKG_VERSION");
