//! The dataset storage layer (spec §6): COCO RLE masks ([`rle`]), frame codecs ([`codec`]), the
//! table schemas ([`schema`]), a streaming Parquet writer ([`write`](mod@write)) and reader
//! ([`read`]), the `dataset.json` manifest ([`manifest`]) and row invariants ([`verify`]). The
//! format is documented for users in `docs/dataset-format.md`.
pub mod codec;
pub mod manifest;
pub mod read;
pub mod rle;
pub mod schema;
pub mod synth;
pub mod verify;
pub mod write;

pub use manifest::{FileEntry, MANIFEST_FILE, Manifest, RolloutInfo, TableKind};
pub use read::{FileInfo, ShardReader, read_file, read_file_info};
pub use rle::Rle;
pub use schema::{
    Difficulty, EpisodeKey, EpisodeRecord, FrameImage, InstanceRecord, PathKind, PredictionRecord,
    SCHEMA_VERSION, Table,
};
pub use write::{ShardWriter, WriterOptions, file_stem};

#[cfg(test)]
mod tests;
