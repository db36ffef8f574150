//! Reading the shards for the perception model: an [`EpisodeIndex`] of the episodes a [`View`]
//! wants (the dataset) and a [`Loader`] that turns them into [`Batch`]es (the batcher), with
//! parallel frame decoding and prefetch. `docs/training.md` describes the order and the views.

pub mod frames;
pub mod index;
pub mod loader;
pub mod mask_targets;

pub use index::read_instances;
pub use index::{EpisodeIndex, EpisodeRef, InstanceInfo};
pub use loader::{Batch, Batches, Loader, LoaderConfig, SampleMeta, frames_to_input};

pub use evr_core::view::{Paths, View};
