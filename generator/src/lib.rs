//! The EVR benchmark generator library: the world and its rendering. Data flows one way:
//! profiles (`manifests/`) → houses → navigation → renders → shards. The shared types and the
//! shards themselves live in `evr-core`.
//!
//! - [`house`]: deterministic procedural houses and their triangle meshes ([`scene`]).
//! - [`nav`]: occupancy grid, collision-checked actions, shortest and random paths ([`geom`]).
//! - [`world`]: a house with its navigation grid under a profile: goals, shortest and random
//!   paths, collision-checked steps, T-step trajectories.
//! - [`viz`]: looking at houses: top-down maps, glTF export, a profile's house statistics and
//!   (with `render`) a pose rendered to PNGs.
//! - [`bench`]: the benchmarks of house synthesis, paths, rendering and generation.
//!
//! With the `render` feature (on by default):
//! - [`render`]: the headless wgpu renderer (RGB, ids, depth, visible and amodal masks).
//! - [`episode`]: one episode rendered into its shard record (dataset, `evr render`, rollouts).
//! - [`spawn`]: spawn sampling and the exact quota allocation.
//! - [`dataset`]: `evr generate`: plans, episodes, shards, manifest.
//! - [`views`]: `evr views`: stage 0's frames of training houses with dense labels.

pub mod bench;
#[cfg(feature = "render")]
pub mod dataset;
#[cfg(feature = "render")]
pub mod episode;
pub mod error;
pub mod geom;
pub mod house;
pub mod nav;
#[cfg(feature = "render")]
pub mod render;
pub mod scene;
#[cfg(feature = "render")]
pub mod spawn;
#[cfg(feature = "render")]
pub mod views;
pub mod viz;
pub mod world;

pub use error::{Error, Result};
