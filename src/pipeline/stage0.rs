//! `evr reproduce`'s stage 0, once per profile before every seed's stage 1: the views of the
//! training houses (`OUT/views`) and the backbone's pretraining on them (`OUT/runs/stage0`),
//! whose exported trunk is where every seed's PP (and SP, unless it warm-starts from PP)
//! begins. A config without `training.stage0` has no stage 0 (its models start from random
//! weights or `--weights`).
use super::{PipelineOptions, Seeds};
use anyhow::{Context, Result};
use evr_core::dense::ViewsConfig;
use evr_core::profile::{HouseLists, Profile};
use evr_core::run::RunDir;
use evr_generator::views::{ViewsOptions, generate_views};
use evr_trainer::model::config::ModelConfig;
use evr_trainer::pretrain::{self, BACKBONE_FILE, PretrainOptions};
use std::path::PathBuf;

/// Renders (or keeps) the views and trains (or resumes, or keeps) stage 0 on all threads; the
/// trunk file stage 1 starts from (None without stage 0) and how each part ended.
pub fn stage0(
    o: &PipelineOptions,
    cfg: &ModelConfig,
    seeds: &Seeds,
) -> Result<(Option<PathBuf>, String)> {
    if cfg.training.stage0.is_none() {
        return Ok((None, "none in this model config".into()));
    }
    let profile = Profile::resolve(&o.profile, &o.manifests)?;
    let lists = HouseLists::load(&o.manifests)?;
    let views_cfg = ViewsConfig::load(&ViewsConfig::path(&o.manifests, &profile.name))?;
    let views = o.out.join("views");
    let v = generate_views(
        &profile,
        &lists,
        &views_cfg,
        &ViewsOptions {
            out: views.clone(),
            workers: o.threads,
            renderer: o.renderer.clone(),
        },
        &crate::progress::Bars::default(),
    )
    .context("stage 0, the views")?;
    if !v.kept {
        evr_evaluator::card::write(&views).context("stage 0, the views' card")?;
    }
    let out = o.run("stage0");
    let run = RunDir::at(&out);
    let how = if run.is_finished() {
        "kept"
    } else if run.is_started() {
        pretrain::resume(&out, false).context("stage 0, resuming")?;
        "resumed"
    } else {
        let opts = PretrainOptions {
            views,
            config: o.model_config(),
            out: out.clone(),
            device: o.device,
            threads: o.threads,
            seed: seeds.first,
            epochs: None,
            checkpoint_every: 50,
            stop_after: None,
        };
        pretrain::pretrain(&opts, false).context("stage 0, training")?;
        "trained"
    };
    let views_how = if v.kept { "kept" } else { "rendered" };
    Ok((
        Some(out.join(BACKBONE_FILE)),
        format!("{} views {views_how}, the backbone {how}", v.views),
    ))
}
