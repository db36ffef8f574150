//! The output folder: every file goes through [`Site::write`], which writes `name.tmp` and
//! renames it (a reader never sees half a file) and counts what was written for the summary.
use crate::error::{Error, Result};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

/// What a file is, for the summary's counts.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Kind {
    /// An HTML page.
    Page,
    /// A frame, mask, map or figure.
    Image,
    /// CSS, JS, data.
    Other,
}

/// The site folder and its running totals (shared by the writer threads).
#[derive(Debug)]
pub(super) struct Site {
    root: PathBuf,
    pages: AtomicU64,
    images: AtomicU64,
    files: AtomicU64,
    bytes: AtomicU64,
}

impl Site {
    /// A site rooted at `root` (created on the first write).
    pub(super) fn new(root: &Path) -> Site {
        Site {
            root: root.to_path_buf(),
            pages: AtomicU64::new(0),
            images: AtomicU64::new(0),
            files: AtomicU64::new(0),
            bytes: AtomicU64::new(0),
        }
    }

    /// Writes `bytes` to `rel` (a `/`-separated path inside the site). No fsync: a site is
    /// regenerated, not recovered, and thousands of small files would each pay for one.
    pub(super) fn write(&self, rel: &str, bytes: &[u8], kind: Kind) -> Result<()> {
        let path = self.root.join(rel);
        let err = |p: &Path, e: std::io::Error| Error::Output {
            path: p.to_path_buf(),
            message: e.to_string(),
        };
        if let Some(dir) = path.parent() {
            std::fs::create_dir_all(dir).map_err(|e| err(dir, e))?;
        }
        let tmp = evr_core::error::tmp_path(&path);
        std::fs::write(&tmp, bytes).map_err(|e| err(&tmp, e))?;
        std::fs::rename(&tmp, &path).map_err(|e| err(&path, e))?;
        let counter = match kind {
            Kind::Page => Some(&self.pages),
            Kind::Image => Some(&self.images),
            Kind::Other => None,
        };
        if let Some(c) = counter {
            c.fetch_add(1, Ordering::Relaxed);
        }
        self.files.fetch_add(1, Ordering::Relaxed);
        self.bytes.fetch_add(bytes.len() as u64, Ordering::Relaxed);
        Ok(())
    }

    /// The folder.
    pub(super) fn root(&self) -> &Path {
        &self.root
    }

    /// (pages, images, files, bytes) written so far.
    pub(super) fn totals(&self) -> (u64, u64, u64, u64) {
        (
            self.pages.load(Ordering::Relaxed),
            self.images.load(Ordering::Relaxed),
            self.files.load(Ordering::Relaxed),
            self.bytes.load(Ordering::Relaxed),
        )
    }
}
