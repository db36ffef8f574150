//! The flags of `evr train`.
pub use super::run_args::RunArgs;
use evr_trainer::TrainStage;
use evr_trainer::data::Paths;
use std::path::PathBuf;

/// Arguments of `evr train`.
#[derive(clap::Args)]
pub struct Args {
    /// 0: the backbone's pretraining on a views dataset (--data VIEWS, from `evr views`);
    /// 1: perception on passive or shortest paths; 2: the policy (needs --perception);
    /// 3: perception fine-tuning on active paths.
    #[arg(long, value_enum, default_value = "1")]
    pub stage: TrainStage,
    /// Which episodes: passive (frame 0 only), shortest, random or active.
    #[arg(long, value_enum, default_value = "shortest")]
    pub paths: Paths,
    /// Dataset directory (stage 0: the views dataset; stage 3: the rollout directory of the
    /// train split).
    #[arg(long)]
    pub data: Option<PathBuf>,
    /// Directory with the val split (default: --data).
    #[arg(long)]
    pub val_data: Option<PathBuf>,
    /// Model config: manifests/models/<name>.json for stages 1 and 3 (default ci.json),
    /// manifests/policies/<name>.json for stage 2 (default ci.json).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Stage 2: the frozen perception (a stage-1 run directory or checkpoint).
    #[arg(long)]
    pub perception: Option<PathBuf>,
    /// Stage 2: render workers, each with its own device.
    #[arg(long, value_parser = crate::commands::workers, default_value_t = 2)]
    pub workers: usize,
    /// Stage 2: policy updates (default: the config's).
    #[arg(long)]
    pub updates: Option<u64>,
    #[command(flatten)]
    pub render: crate::commands::RenderArgs,
    /// Run directory to create.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// The run directory or checkpoint to start from: the stage-1 model in stage 3, a warm
    /// start in stage 1 (e.g. SP from the PP run).
    #[arg(long)]
    pub from: Option<PathBuf>,
    /// Stage 1: torchvision-named ResNet weights (safetensors) for the backbone.
    #[arg(long)]
    pub weights: Option<PathBuf>,
    /// Stages 1 and 3 with a frozen trunk (`freeze_at` 4): run it on every epoch's frames
    /// instead of computing each episode's C4 maps once (to measure what that saves).
    #[arg(long)]
    pub no_c4_cache: bool,
    /// Continue the run in this directory from its last checkpoint (all other options come
    /// from its run.json).
    #[arg(long)]
    pub resume: Option<PathBuf>,
    #[command(flatten)]
    pub run: RunArgs,
}
