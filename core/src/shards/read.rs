//! Typed, streaming reader of shard files: opens a Parquet file, checks its `evr` metadata
//! (schema version and table) and columns, then yields records one row group at a time.
//!
//! Arbitrary bytes give an `Err`, never a panic: every access is checked, and as a last line
//! of defence the Parquet decoding itself runs under `catch_unwind` (a panic inside a
//! dependency on a malformed file becomes [`Error::Shard`]).
use super::schema::{EVR_METADATA_KEY, EpisodeKey, EpisodeRecord, SCHEMA_VERSION, Table};
use crate::error::{Error, Result};
use arrow_array::RecordBatch;
use parquet::arrow::ProjectionMask;
use parquet::arrow::arrow_reader::{
    ArrowReaderMetadata, ArrowReaderOptions, ParquetRecordBatchReaderBuilder, RowSelection,
};
use std::collections::VecDeque;
use std::fs::File;
use std::marker::PhantomData;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::{Path, PathBuf};

/// What a shard file's footer says about it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FileInfo {
    /// Table name from the `evr` metadata.
    pub table: String,
    /// Schema version from the `evr` metadata.
    pub schema_version: u32,
    /// Generator version from the `evr` metadata.
    pub generator_version: String,
    /// Total rows.
    pub rows: u64,
    /// Number of row groups.
    pub row_groups: usize,
    /// The `huggingface` metadata value, if present.
    pub huggingface: Option<String>,
}

fn guarded<R>(path: &Path, row: Option<usize>, f: impl FnOnce() -> Result<R>) -> Result<R> {
    match catch_unwind(AssertUnwindSafe(f)) {
        Ok(r) => r,
        Err(_) => Err(Error::shard(path, row, "malformed file (decoder panicked)")),
    }
}

fn load_metadata(path: &Path) -> Result<(File, ArrowReaderMetadata, FileInfo)> {
    let file = File::open(path).map_err(|e| Error::io(path, e))?;
    guarded(path, None, || {
        let meta = ArrowReaderMetadata::load(&file, ArrowReaderOptions::new())
            .map_err(|e| Error::shard(path, None, e.to_string()))?;
        let fm = meta.metadata().file_metadata();
        let kv = fm.key_value_metadata();
        let get = |key: &str| {
            kv.and_then(|kv| kv.iter().find(|k| k.key == key))
                .and_then(|k| k.value.clone())
        };
        let evr = get(EVR_METADATA_KEY)
            .ok_or_else(|| Error::shard(path, None, "no `evr` metadata: not an evr shard"))?;
        let v: serde_json::Value = serde_json::from_str(&evr)
            .map_err(|e| Error::shard(path, None, format!("bad `evr` metadata: {e}")))?;
        let schema_version = v["schema_version"]
            .as_u64()
            .and_then(|x| u32::try_from(x).ok())
            .ok_or_else(|| Error::shard(path, None, "`evr` metadata lacks schema_version"))?;
        let rows = u64::try_from(fm.num_rows())
            .map_err(|_| Error::shard(path, None, "negative row count"))?;
        let info = FileInfo {
            table: v["table"].as_str().unwrap_or_default().to_string(),
            schema_version,
            generator_version: v["generator_version"]
                .as_str()
                .unwrap_or_default()
                .to_string(),
            rows,
            row_groups: meta.metadata().num_row_groups(),
            huggingface: get(super::schema::HF_METADATA_KEY),
        };
        if info.schema_version != SCHEMA_VERSION {
            return Err(Error::shard(
                path,
                None,
                format!(
                    "schema version {} (this build reads {SCHEMA_VERSION})",
                    info.schema_version
                ),
            ));
        }
        Ok((meta, info))
    })
    .map(|(m, i)| (file, m, i))
}

/// Reads only the footer of a shard file and checks its schema version.
pub fn read_file_info(path: &Path) -> Result<FileInfo> {
    load_metadata(path).map(|(_, _, i)| i)
}

/// Streams the records of one shard file, a row group at a time.
#[derive(Debug)]
pub struct ShardReader<T: Table> {
    path: PathBuf,
    meta: ArrowReaderMetadata,
    info: FileInfo,
    next_group: usize,
    rows_done: usize,
    pending: VecDeque<T>,
    failed: bool,
    _t: PhantomData<T>,
}

impl<T: Table> ShardReader<T> {
    /// Opens `path` and checks schema version, table name and columns.
    pub fn open(path: &Path) -> Result<ShardReader<T>> {
        let (_file, meta, info) = load_metadata(path)?;
        if info.table != T::NAME {
            return Err(Error::shard(
                path,
                None,
                format!("holds table `{}`, expected `{}`", info.table, T::NAME),
            ));
        }
        if meta.schema().fields() != T::schema().fields() {
            return Err(Error::shard(
                path,
                None,
                format!(
                    "columns differ from the {} schema v{SCHEMA_VERSION}",
                    T::NAME
                ),
            ));
        }
        Ok(ShardReader {
            path: path.to_path_buf(),
            meta,
            info,
            next_group: 0,
            rows_done: 0,
            pending: VecDeque::new(),
            failed: false,
            _t: PhantomData,
        })
    }

    /// The footer information.
    pub fn info(&self) -> &FileInfo {
        &self.info
    }

    /// The file being read.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Index (within the file) of the first row of the next row group.
    pub fn rows_done(&self) -> usize {
        self.rows_done
    }

    /// Rows of each row group, from the footer.
    pub fn group_sizes(&self) -> Vec<usize> {
        let md = self.meta.metadata();
        (0..self.info.row_groups)
            .map(|g| md.row_group(g).num_rows().max(0) as usize)
            .collect()
    }

    /// Reads the next row group; None at the end of the file.
    pub fn next_group(&mut self) -> Result<Option<Vec<T>>> {
        if self.next_group >= self.info.row_groups {
            return Ok(None);
        }
        let rows = self.read_group(self.next_group)?;
        self.next_group += 1;
        self.rows_done += rows.len();
        Ok(Some(rows))
    }

    /// Reads row group `g` in any order (a shuffling loader's access); errors name the file
    /// and the group's first row.
    pub fn read_group(&self, g: usize) -> Result<Vec<T>> {
        self.decode_group(g, None)
    }

    /// Reads only rows `rows` (indices inside the group, ascending, no repeats) of row group
    /// `g`, in that order: the other rows' values are skipped, not decoded (a loader whose view
    /// uses one episode of several per group reads only that one).
    pub fn read_group_rows(&self, g: usize, rows: &[usize]) -> Result<Vec<T>> {
        if let Some(&n) = self.group_sizes().get(g)
            && (rows.windows(2).any(|w| w[0] >= w[1]) || rows.last().is_some_and(|&r| r >= n))
        {
            return Err(Error::shard(
                &self.path,
                None,
                format!("row group {g}: rows {rows:?} are not ascending indices below {n}"),
            ));
        }
        self.decode_group(g, Some(rows))
    }

    /// Records of row group `g` (all rows, or the selected ones); errors name the file, the
    /// group and the row.
    fn decode_group(&self, g: usize, rows: Option<&[usize]>) -> Result<Vec<T>> {
        let batches = self.group_batches(g, None, rows)?;
        let first_row: usize = self.group_sizes()[..g].iter().sum();
        let path = &self.path;
        guarded(path, Some(first_row), || {
            let mut out = Vec::new();
            for batch in &batches {
                let recs = T::from_batch(batch).map_err(|e| {
                    let k = out.len() + e.row.unwrap_or(0);
                    let row = rows.map_or(k, |rs| rs[k.min(rs.len().saturating_sub(1))]);
                    Error::shard(
                        path,
                        Some(first_row + row),
                        format!("row group {g}: {}", e.message),
                    )
                })?;
                out.extend(recs);
            }
            Ok(out)
        })
    }

    /// Reads only the named top-level columns of row group `g` as Arrow batches (column
    /// projection: the other columns are neither read nor decompressed). Unknown names are an
    /// error naming the column.
    pub fn read_group_columns(&self, g: usize, columns: &[&str]) -> Result<Vec<RecordBatch>> {
        let schema = T::schema();
        let mut roots = Vec::with_capacity(columns.len());
        for c in columns {
            let i = schema.index_of(c).map_err(|_| {
                Error::shard(
                    &self.path,
                    None,
                    format!("table {} has no column `{c}`", T::NAME),
                )
            })?;
            roots.push(i);
        }
        self.group_batches(g, Some(roots), None)
    }

    /// The Arrow batches of row group `g`: all columns or the given root columns, all rows or
    /// the given ones (ascending rows of the group). Each call opens its own file handle, so
    /// row groups may be read from several threads at once.
    fn group_batches(
        &self,
        g: usize,
        roots: Option<Vec<usize>>,
        rows: Option<&[usize]>,
    ) -> Result<Vec<RecordBatch>> {
        let path = self.path.clone();
        if g >= self.info.row_groups {
            return Err(Error::shard(
                &path,
                None,
                format!("no row group {g} (the file has {})", self.info.row_groups),
            ));
        }
        let first_row: usize = self.group_sizes()[..g].iter().sum();
        let group_rows = self.group_sizes()[g];
        let file = File::open(&path).map_err(|e| Error::io(&path, e))?;
        let meta = self.meta.clone();
        let at = |e: String| Error::shard(&path, Some(first_row), format!("row group {g}: {e}"));
        guarded(&path, Some(first_row), || {
            let mut builder = ParquetRecordBatchReaderBuilder::new_with_metadata(file, meta)
                .with_row_groups(vec![g])
                .with_batch_size(group_rows.clamp(1, 1 << 16));
            if let Some(roots) = roots {
                let mask = ProjectionMask::roots(builder.parquet_schema(), roots);
                builder = builder.with_projection(mask);
            }
            if let Some(rows) = rows {
                let ranges = rows.iter().map(|&r| r..r + 1);
                builder = builder
                    .with_row_selection(RowSelection::from_consecutive_ranges(ranges, group_rows));
            }
            let reader = builder.build().map_err(|e| at(e.to_string()))?;
            let mut out = Vec::new();
            let mut read = 0;
            for batch in reader {
                let batch = batch.map_err(|e| at(e.to_string()))?;
                read += batch.num_rows();
                out.push(batch);
            }
            let want = rows.map_or(group_rows, <[usize]>::len);
            if read != want {
                return Err(at(format!("yielded {read} rows, expected {want}")));
            }
            Ok(out)
        })
    }

    /// Reads every remaining record into memory.
    pub fn read_all(mut self) -> Result<Vec<T>> {
        let mut out = Vec::new();
        while let Some(g) = self.next_group()? {
            out.extend(g);
        }
        Ok(out)
    }
}

impl ShardReader<EpisodeRecord> {
    /// The [`EpisodeKey`]s of row group `g`, reading only their three columns.
    pub fn read_keys(&self, g: usize) -> Result<Vec<EpisodeKey>> {
        let mut out = Vec::new();
        for batch in self.read_group_columns(g, &EpisodeKey::COLUMNS)? {
            let keys = EpisodeKey::from_batch(&batch).map_err(|e| {
                Error::shard(
                    &self.path,
                    e.row.map(|r| r + out.len()),
                    format!("row group {g}: {}", e.message),
                )
            })?;
            out.extend(keys);
        }
        Ok(out)
    }
}

impl<T: Table> Iterator for ShardReader<T> {
    type Item = Result<T>;
    fn next(&mut self) -> Option<Result<T>> {
        loop {
            if let Some(r) = self.pending.pop_front() {
                return Some(Ok(r));
            }
            if self.failed {
                return None;
            }
            match self.next_group() {
                Ok(Some(g)) => self.pending.extend(g),
                Ok(None) => return None,
                Err(e) => {
                    self.failed = true;
                    return Some(Err(e));
                }
            }
        }
    }
}

/// Reads a whole shard file of table `T`.
pub fn read_file<T: Table>(path: &Path) -> Result<Vec<T>> {
    ShardReader::<T>::open(path)?.read_all()
}
