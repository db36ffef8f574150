//! The core library's error type, and atomic writes.
use std::path::PathBuf;

/// Everything that can go wrong reading or writing the shared files (profiles, shards, masks,
/// images), each naming what it concerns.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// Reading or writing a file failed.
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// A JSON document could not be parsed.
    #[error("{path}: {message}")]
    Json { path: PathBuf, message: String },
    /// A profile field holds an impossible value.
    #[error("profile {profile}: field `{field}`: {message}")]
    Profile {
        profile: String,
        field: String,
        message: String,
    },
    /// A house manifest is malformed.
    #[error("{path}: line {line}: {message}")]
    Manifest {
        path: PathBuf,
        line: usize,
        message: String,
    },
    /// Image encoding or decoding failed.
    #[error("image {what}: {message}")]
    Image { what: String, message: String },
    /// A COCO RLE mask string is malformed.
    #[error("rle: {message}")]
    Rle { message: String },
    /// A shard file (Parquet) or manifest is malformed or fails a check; names the file and row.
    #[error("{}{}: {message}", path.display(), row.map(|r| format!(" row {r}")).unwrap_or_default())]
    Shard {
        path: PathBuf,
        row: Option<usize>,
        message: String,
    },
    /// A training run's directory cannot be used (e.g. it already holds a run).
    #[error("{}: {message}", path.display())]
    Run { path: PathBuf, message: String },
    /// A command-line style argument was malformed.
    #[error("invalid {what}: {message}")]
    Invalid { what: String, message: String },
}

/// Result with the core's [`Error`].
pub type Result<T> = std::result::Result<T, Error>;

impl Error {
    /// An I/O error on `path`.
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Error::Io {
            path: path.into(),
            source,
        }
    }
    /// A shard error on `path` (optionally at `row`).
    pub fn shard(path: impl Into<PathBuf>, row: Option<usize>, message: impl Into<String>) -> Self {
        Error::Shard {
            path: path.into(),
            row,
            message: message.into(),
        }
    }
    /// An invalid-argument error.
    pub fn invalid(what: impl Into<String>, message: impl Into<String>) -> Self {
        Error::Invalid {
            what: what.into(),
            message: message.into(),
        }
    }
}

/// Writes `bytes` to `path` atomically: a temporary file beside it, then a rename, so an
/// interrupted write never leaves a half-written file under the final name.
pub fn write_atomic(path: &std::path::Path, bytes: &[u8]) -> Result<()> {
    use std::io::Write;
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    }
    let tmp = tmp_path(path);
    let mut f = std::fs::File::create(&tmp).map_err(|e| Error::io(&tmp, e))?;
    f.write_all(bytes).map_err(|e| Error::io(&tmp, e))?;
    f.sync_all().map_err(|e| Error::io(&tmp, e))?;
    drop(f);
    std::fs::rename(&tmp, path).map_err(|e| Error::io(path, e))
}

/// The temporary name used while `path` is being written (`name.tmp`).
pub fn tmp_path(path: &std::path::Path) -> PathBuf {
    let mut name = path.file_name().unwrap_or_default().to_os_string();
    name.push(".tmp");
    path.with_file_name(name)
}
