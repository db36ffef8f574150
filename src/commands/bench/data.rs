//! The dataset and configs a trainer benchmark reads.
use crate::commands::RenderArgs;
use crate::progress::Bars;
use anyhow::Result;
use evr_core::profile::{HouseLists, Profile};
use evr_generator::bench::generate::scratch_dataset;
use std::path::{Path, PathBuf};

/// The dataset a trainer benchmark reads: `--data DIR`, or a scratch dataset of a profile's
/// first `--houses` train houses, generated once into `<out>/<profile>`.
#[derive(clap::Args)]
pub struct BenchData {
    /// Profile (name or path): its configs, and the scratch dataset's houses and sizes.
    #[arg(long, default_value = "ci")]
    pub profile: String,
    /// An existing dataset directory instead of the scratch one.
    #[arg(long)]
    data: Option<PathBuf>,
    /// Train houses of the scratch dataset.
    #[arg(long, default_value_t = 4)]
    houses: usize,
    /// Scratch folder (the dataset goes to <out>/<profile>).
    #[arg(long, default_value = "/tmp/evr-bench-loader")]
    out: PathBuf,
}

impl BenchData {
    /// The dataset directory (generating the scratch one if needed).
    pub fn dir(&self, render: &RenderArgs, manifests: &Path) -> Result<PathBuf> {
        if let Some(d) = &self.data {
            return Ok(d.clone());
        }
        let full = Profile::resolve(&self.profile, manifests)?;
        let lists = HouseLists::load(manifests)?;
        let renderer = render.options()?;
        let bars = Bars::default();
        Ok(scratch_dataset(
            &full,
            &lists,
            self.houses,
            &self.out,
            &renderer,
            &bars,
        )?)
    }

    /// The dataset directory and the model config: `config`, else the profile's.
    pub fn with_model(
        &self,
        config: Option<PathBuf>,
        render: &RenderArgs,
        manifests: &Path,
    ) -> Result<(PathBuf, PathBuf)> {
        let config = self.config(config, "models", manifests);
        Ok((self.dir(render, manifests)?, config))
    }

    /// `given`, else the profile's config in `manifests/<kind>/` (`models`, `policies`).
    pub fn config(&self, given: Option<PathBuf>, kind: &str, manifests: &Path) -> PathBuf {
        given.unwrap_or_else(|| manifests.join(kind).join(format!("{}.json", self.profile)))
    }
}

/// Where the trainer's models run: libtorch's threads and device.
#[derive(clap::Args)]
pub struct Torch {
    /// libtorch threads.
    #[arg(long, default_value_t = 2)]
    pub threads: usize,
    /// cpu, cuda or cuda:N.
    #[arg(long, default_value = "cpu")]
    pub device: evr_trainer::device::DeviceSpec,
    /// Perception forward passes: fp32, or bf16 autocast (for CUDA GPUs with bf16 units).
    #[arg(long, value_enum, default_value = "fp32")]
    pub precision: evr_trainer::precision::Precision,
}
