//! Streaming, deterministic Parquet writer for the shard tables.
//!
//! Records are buffered into row groups of `rows_per_group` rows, zstd-compressed, written to
//! `<name>.tmp` and renamed to `<name>` when the file is complete; a file that grows past
//! `max_file_bytes` is closed and the next one started. File names:
//! `{table}-{split}-{index:05}.parquet` (see [`file_stem`]; the generator names episode files by
//! group instead, with [`ShardWriter::with_stem`]). The same records give
//! the same bytes: `created_by` is the fixed string `evr-generator <version>` and nothing
//! time-dependent is written.
use super::manifest::{FileEntry, TableKind, hex};
use super::schema::{EVR_METADATA_KEY, HF_METADATA_KEY, Table, evr_metadata, hf_metadata};
use crate::error::{Error, Result, tmp_path};
use crate::profile::{ShardConfig, Split};
use parquet::arrow::ArrowWriter;
use parquet::basic::{Compression, ZstdLevel};
use parquet::file::metadata::KeyValue;
use parquet::file::properties::WriterProperties;
use sha2::{Digest, Sha256};
use std::io::Write;
use std::marker::PhantomData;
use std::path::{Path, PathBuf};

/// zstd level used for every shard.
pub const ZSTD_LEVEL: i32 = 3;

/// Layout options of a [`ShardWriter`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct WriterOptions {
    /// Rows per Parquet row group.
    pub rows_per_group: usize,
    /// Start a new file once a file reaches this many bytes (checked after each row group).
    pub max_file_bytes: u64,
}

impl WriterOptions {
    /// Options from the profile's shard settings (`max_file_mb` counts 10^6 bytes).
    pub fn from_config(c: &ShardConfig) -> WriterOptions {
        WriterOptions {
            rows_per_group: c.episodes_per_row_group.max(1),
            max_file_bytes: c.max_file_mb.saturating_mul(1_000_000).max(1),
        }
    }
}

/// The file-name stem of a table's shards: `instances-train`.
pub fn file_stem(table: TableKind, split: Split) -> String {
    format!("{}-{}", table.name(), split.name())
}

/// Parquet writer properties shared by every shard of table `T`.
pub fn writer_properties<T: Table>(rows_per_group: usize) -> Result<WriterProperties> {
    let level =
        ZstdLevel::try_new(ZSTD_LEVEL).map_err(|e| Error::invalid("zstd level", e.to_string()))?;
    Ok(WriterProperties::builder()
        .set_compression(Compression::ZSTD(level))
        .set_created_by(format!("evr-generator {}", crate::GENERATOR_VERSION))
        .set_max_row_group_row_count(Some(rows_per_group.max(1)))
        .set_key_value_metadata(Some(vec![
            KeyValue::new(HF_METADATA_KEY.to_string(), hf_metadata::<T>()),
            KeyValue::new(EVR_METADATA_KEY.to_string(), evr_metadata::<T>()),
        ]))
        .build())
}

/// The table's schema carrying the `huggingface` and `evr` metadata. pyarrow (and so
/// `datasets`) takes schema metadata from the embedded `ARROW:schema`, not from the Parquet
/// key-value list, so the keys are stored in both.
pub fn schema_with_metadata<T: Table>() -> arrow_schema::SchemaRef {
    let meta = [
        (HF_METADATA_KEY.to_string(), hf_metadata::<T>()),
        (EVR_METADATA_KEY.to_string(), evr_metadata::<T>()),
    ];
    std::sync::Arc::new(
        T::schema().as_ref().clone().with_metadata(
            meta.into_iter()
                .collect::<std::collections::HashMap<_, _>>(),
        ),
    )
}

/// A file sink that hashes and counts what passes through it.
struct HashingFile {
    file: std::io::BufWriter<std::fs::File>,
    hasher: Sha256,
    bytes: u64,
}

impl Write for HashingFile {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        let n = self.file.write(buf)?;
        self.hasher.update(&buf[..n]);
        self.bytes += n as u64;
        Ok(n)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        self.file.flush()
    }
}

struct OpenFile {
    writer: ArrowWriter<HashingFile>,
    name: String,
    path: PathBuf,
    tmp: PathBuf,
    rows: u64,
}

/// Streams records of table `T` for one split into size-limited Parquet files.
pub struct ShardWriter<T: Table> {
    dir: PathBuf,
    split: Split,
    stem: String,
    opts: WriterOptions,
    buffer: Vec<T>,
    current: Option<OpenFile>,
    next_index: usize,
    files: Vec<FileEntry>,
    _t: PhantomData<T>,
}

impl<T: Table> ShardWriter<T> {
    /// A writer for `split` into directory `dir` (created if needed).
    pub fn new(dir: &Path, split: Split, opts: WriterOptions) -> Result<ShardWriter<T>> {
        std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
        if opts.rows_per_group == 0 || opts.max_file_bytes == 0 {
            return Err(Error::invalid(
                "shard writer options",
                "sizes must be positive",
            ));
        }
        Ok(ShardWriter {
            dir: dir.to_path_buf(),
            split,
            stem: file_stem(T::KIND, split),
            opts,
            buffer: Vec::with_capacity(opts.rows_per_group),
            current: None,
            next_index: 0,
            files: Vec::new(),
            _t: PhantomData,
        })
    }

    /// A writer whose files are named `<stem>-NNNNN.parquet` (e.g. one writer per house group).
    pub fn with_stem(
        dir: &Path,
        split: Split,
        stem: &str,
        opts: WriterOptions,
    ) -> Result<ShardWriter<T>> {
        let mut w = ShardWriter::new(dir, split, opts)?;
        w.stem = stem.to_string();
        Ok(w)
    }

    /// Name of the `index`-th file of this writer.
    pub fn file_name(&self, index: usize) -> String {
        format!("{}-{index:05}.parquet", self.stem)
    }

    /// Appends one record; a full row group is written out immediately.
    pub fn append(&mut self, rec: T) -> Result<()> {
        if rec.split() != self.split {
            return Err(Error::invalid(
                "shard record",
                format!(
                    "{} record in a {} writer",
                    rec.split().name(),
                    self.split.name()
                ),
            ));
        }
        self.buffer.push(rec);
        if self.buffer.len() >= self.opts.rows_per_group {
            self.flush_group()?;
        }
        Ok(())
    }

    /// Rows appended so far (written or buffered).
    pub fn rows(&self) -> u64 {
        self.files.iter().map(|f| f.rows).sum::<u64>()
            + self.current.as_ref().map_or(0, |c| c.rows)
            + self.buffer.len() as u64
    }

    fn open(&mut self) -> Result<OpenFile> {
        let name = self.file_name(self.next_index);
        self.next_index += 1;
        let path = self.dir.join(&name);
        let tmp = tmp_path(&path);
        let file = std::fs::File::create(&tmp).map_err(|e| Error::io(&tmp, e))?;
        let sink = HashingFile {
            file: std::io::BufWriter::with_capacity(1 << 20, file),
            hasher: Sha256::new(),
            bytes: 0,
        };
        let props = writer_properties::<T>(self.opts.rows_per_group)?;
        let writer = ArrowWriter::try_new(sink, schema_with_metadata::<T>(), Some(props))
            .map_err(|e| Error::shard(&tmp, None, e.to_string()))?;
        Ok(OpenFile {
            writer,
            name,
            path,
            tmp,
            rows: 0,
        })
    }

    fn flush_group(&mut self) -> Result<()> {
        if self.buffer.is_empty() {
            return Ok(());
        }
        let mut cur = match self.current.take() {
            Some(c) => c,
            None => self.open()?,
        };
        let batch = T::to_batch(&self.buffer)?
            .with_schema(schema_with_metadata::<T>())
            .map_err(|e| Error::shard(&cur.tmp, None, e.to_string()))?;
        cur.writer
            .write(&batch)
            .and_then(|_| cur.writer.flush())
            .map_err(|e| Error::shard(&cur.tmp, None, e.to_string()))?;
        cur.rows += self.buffer.len() as u64;
        self.buffer.clear();
        if cur.writer.bytes_written() as u64 >= self.opts.max_file_bytes {
            self.close(cur)?;
        } else {
            self.current = Some(cur);
        }
        Ok(())
    }

    fn close(&mut self, cur: OpenFile) -> Result<()> {
        let OpenFile {
            writer,
            name,
            path,
            tmp,
            rows,
        } = cur;
        let mut sink = writer
            .into_inner()
            .map_err(|e| Error::shard(&tmp, None, e.to_string()))?;
        sink.flush().map_err(|e| Error::io(&tmp, e))?;
        let HashingFile {
            file,
            hasher,
            bytes,
        } = sink;
        let file = file
            .into_inner()
            .map_err(|e| Error::io(&tmp, e.into_error()))?;
        file.sync_all().map_err(|e| Error::io(&tmp, e))?;
        drop(file);
        std::fs::rename(&tmp, &path).map_err(|e| Error::io(&path, e))?;
        self.files.push(FileEntry {
            name,
            table: T::KIND,
            split: self.split,
            rows,
            bytes,
            sha256: hex(&hasher.finalize()),
        });
        Ok(())
    }

    /// Writes what is buffered, closes the last file and returns every file written (at least
    /// one: a split without rows still gets an empty file carrying the schema).
    pub fn finish(mut self) -> Result<Vec<FileEntry>> {
        self.flush_group()?;
        if self.current.is_none() && self.files.is_empty() {
            let f = self.open()?;
            self.current = Some(f);
        }
        if let Some(cur) = self.current.take() {
            self.close(cur)?;
        }
        Ok(std::mem::take(&mut self.files))
    }
}
