//! The one definition of the shard tables: typed records, their Arrow schemas, the conversions
//! between them, and the Parquet key-value metadata (`huggingface`, `evr`). The writer, the
//! reader and `verify` all go through this module.
//!
//! Conventions (see `camera.rs`): boxes are `[x0, y0, x1, y1]` f32 in *image* pixel
//! coordinates with exclusive ends; amodal boxes may leave the image (negative or beyond W/H).
//! The box of an empty mask is `[0, 0, 0, 0]`. Visible masks are RLEs of the image (W × H),
//! amodal masks RLEs of the canvas ((W + 2b) × (H + 2b)).
//!
//! One table a file (`instance`, `episode`, `predictions`, `views`): its record type and its [`Table`]
//! codec. What the codecs share sits beside them: `fields` (the Arrow fields and types the
//! schemas are built from), `encode` (values → Arrow arrays, for `to_batch`), `decode` (Arrow
//! arrays → values, every access checked, for `from_batch`), and `metadata` (the Parquet
//! key-value values). `domain` holds the enumerations the tables store by name; `columns`
//! says what each column means, for readers.
use crate::error::Result;
use crate::profile::Split;
use arrow_array::RecordBatch;
use arrow_schema::SchemaRef;
use serde::{Deserialize, Serialize};

/// Version of the shard schema; bumped on any incompatible change of columns or meaning.
pub const SCHEMA_VERSION: u32 = 1;

pub mod columns;
mod decode;
mod domain;
mod encode;
mod episode;
mod fields;
mod instance;
mod metadata;
mod predictions;
mod views;

pub use crate::bbox::PixelBox;
pub use decode::DecodeError;
pub use domain::{Difficulty, PathKind};
pub use episode::{EpisodeKey, EpisodeRecord, FrameImage};
pub use instance::InstanceRecord;
pub use metadata::{
    EVR_METADATA_KEY, HF_METADATA_KEY, evr_metadata, hf_metadata, hf_yaml_features,
};
pub use predictions::PredictionRecord;
pub use views::{DensePlanes, ViewRecord};

/// The tables of the shards (a dataset's two, the predictions the trainer writes, and the
/// views of stage 0).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum TableKind {
    /// One row per instance (`instances-*.parquet`).
    Instances,
    /// One row per episode (`episodes-*.parquet`).
    Episodes,
    /// One row per (episode, step) of a model's predictions (`predictions-*.parquet`).
    Predictions,
    /// One row per view of a training house with dense labels, stage 0's data
    /// (`views-*.parquet`).
    Views,
}

impl TableKind {
    /// The name used in file names and in the Parquet metadata.
    pub const fn name(self) -> &'static str {
        match self {
            TableKind::Instances => "instances",
            TableKind::Episodes => "episodes",
            TableKind::Predictions => "predictions",
            TableKind::Views => "views",
        }
    }
}

/// A table stored in shards: its name, Arrow schema and batch conversions.
pub trait Table: Sized + Clone + PartialEq + std::fmt::Debug + Send + 'static {
    /// Which table this is.
    const KIND: TableKind;
    /// Table name used in file names and metadata (`episodes`, `instances`).
    const NAME: &'static str = Self::KIND.name();
    /// The Arrow schema (without metadata).
    fn schema() -> SchemaRef;
    /// Records → one record batch.
    fn to_batch(rows: &[Self]) -> Result<RecordBatch>;
    /// One record batch → records; every failure is an error, never a panic.
    fn from_batch(batch: &RecordBatch) -> std::result::Result<Vec<Self>, DecodeError>;
    /// Split of a record (used for file naming checks).
    fn split(&self) -> Split;
}
