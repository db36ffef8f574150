//! EVR evaluation: the paper's metrics (spec §8) on predictions, tables and figures, and the
//! dataset statistics (appendix table, Figure 3).
//!
//! Table 1 flows `predictions` (a predictions table against the dataset's frame-0 truth, via
//! `metrics`) → `protocol` (instances, groups, rows, bootstrap intervals, paired differences)
//! → `latex` and `results` (the files); `run` reads `rows.json` and drives it (`evr eval`).

pub mod baselines;
pub mod bootstrap;
pub mod browse;
pub mod card;
pub mod confusion;
pub mod dataset_stats;
pub mod error;
pub mod evaluation;
pub mod figures;
pub mod latex;
pub mod metrics;
pub mod paper_figures;
pub mod path_types;
pub mod policy_reward;
pub mod predictions;
pub mod protocol;
pub mod results;
pub mod run;
pub mod seeds;

pub use error::{Error, Result};
pub use run::{EvalOptions, EvalReport, evaluate_run};
