//! EVR evaluation: the paper's metrics (SPEC §8) on predictions, tables and figures, and the
//! dataset statistics (appendix table, Figure 3).

pub mod dataset_stats;
pub mod error;
pub mod figures;
pub mod metrics;

pub use error::{Error, Result};
