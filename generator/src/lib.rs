//! The EVR benchmark generator library: everything the trainer and evaluator need to know about
//! the world. Data flows one way: profiles (`manifests/`) → houses → navigation → renders → shards.
//!
//! - [`categories`], [`actions`], [`pose`], [`camera`]: the shared definitions, defined once here.
//! - [`bbox`], [`mask`], [`canvas`]: the one pixel box, binary mask (IoUs, COCO RLE) and the
//!   image ↔ amodal-canvas geometry, used by the renderer, the shards, the metrics and the reward.
//! - [`profile`]: the validated profile (seed, splits, image sizes, quotas, …).
//! - [`house`]: deterministic procedural houses and their triangle meshes ([`scene`]).
//! - [`nav`]: occupancy grid, collision-checked actions, shortest and random paths.
//! - [`render`]: the headless wgpu renderer (RGB, ids, depth, visible and amodal masks).
//! - [`world`]: a house with its navigation grid under a profile: goals, shortest and random
//!   paths, collision-checked steps, T-step trajectories.
//! - [`episode`]: one episode rendered into its shard record (dataset, `evr render`, rollouts).
//! - [`spawn`]: spawn sampling and the exact quota allocation.
//! - [`shards`]: the dataset's storage layer (Parquet shards, COCO RLE masks, manifest).
//! - [`viz`]: top-down maps and glTF export for looking at a house.

pub mod actions;
pub mod bbox;
pub mod camera;
pub mod canvas;
pub mod categories;
pub mod dataset;
pub mod episode;
pub mod error;
pub mod geom;
pub mod house;
pub mod mask;
pub mod nav;
pub mod pose;
pub mod profile;
pub mod render;
pub mod rng;
pub mod scene;
pub mod shards;
pub mod spawn;
pub mod viz;
pub mod world;

pub use error::{Error, Result};

/// Version of the generator, recorded in every dataset manifest.
pub const GENERATOR_VERSION: &str = env!("CARGO_PKG_VERSION");
