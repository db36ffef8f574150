//! Progress reports from long library calls, for the caller's progress bars.

/// Progress reports for the caller's progress bars.
pub trait Progress: Sync {
    /// A new phase of `total` steps begins.
    fn start(&self, what: &str, total: u64);
    /// One step done.
    fn inc(&self, n: u64);
    /// The phase ended.
    fn finish(&self);
}
