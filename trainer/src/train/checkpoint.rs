//! Checkpoints: one safetensors file per checkpoint holding the model's variables
//! (`model.<name>`, BatchNorm statistics included), the optimiser's buffers (SGD momentum
//! `sgd.momentum.<name>`, RMSProp `rmsprop.square_avg.<name>`, …) and the position in training
//! (`state.*` scalars), and its own checksum (`state.sha256`: sha256 over every other tensor's
//! name, shape, kind and bytes in name order), checked on load so that a flipped weight byte is
//! an error naming the file, never other predictions. Written to a `.tmp` file and renamed, so
//! a kill leaves the previous checkpoint intact.
//!
//! No random-number state is stored because training draws none from a stream that outlives a
//! step: the loader's order is a function of (seed, epoch), stage 2 draws its actions from a
//! stream derived from (seed, update), the models are initialised once from the seed, and they
//! have no dropout. The position is therefore all a resumed run needs.
use crate::{Error, Result};
use evr_core::run::RunDir;
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use tch::{Kind, Tensor, nn};

const MODEL_PREFIX: &str = "model.";

/// The checksum tensor's name (32 bytes, u8).
const CHECKSUM: &str = "state.sha256";

/// sha256 over `named` (sorted by name): each tensor's name, shape, kind and bytes.
fn checksum<'a>(named: impl IntoIterator<Item = (&'a String, &'a Tensor)>) -> Result<Vec<u8>> {
    use sha2::{Digest, Sha256};
    let mut h = Sha256::new();
    for (name, t) in named {
        h.update(name.as_bytes());
        h.update(format!("{:?}{:?}", t.size(), t.kind()).as_bytes());
        let flat = t.contiguous().reshape([-1]);
        let bytes = if flat.kind() == Kind::Uint8 {
            flat
        } else {
            flat.view_dtype(Kind::Uint8)
        };
        h.update(Vec::<u8>::try_from(&bytes)?);
    }
    Ok(h.finalize().to_vec())
}

/// Where training stands.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Position {
    /// Epoch being trained (0-based).
    pub epoch: u64,
    /// Batches of that epoch already done.
    pub batch: u64,
    /// Optimiser steps done in all.
    pub step: u64,
    /// Best validation score so far (−1 before the first validation).
    pub best_score: f64,
    /// Epoch (1-based) of the best score, 0 if none.
    pub best_epoch: u64,
    /// Optimiser step of the best score (None before the first validation; stage 2's initial
    /// policy is step 0).
    pub best_step: Option<u64>,
}

impl Position {
    /// The start of training.
    pub const START: Position = Position {
        epoch: 0,
        batch: 0,
        step: 0,
        best_score: -1.0,
        best_epoch: 0,
        best_step: None,
    };
}

/// An optimiser whose buffers a checkpoint stores (every name starts with [`Self::prefix`]).
pub trait OptimizerState {
    /// The prefix of the optimiser's tensor names, e.g. `sgd.`.
    fn prefix(&self) -> &'static str;
    /// The buffers, named.
    fn state(&self) -> Vec<(String, Tensor)>;
    /// Restores the buffers from tensors named as [`Self::state`] names them.
    fn load_state(&mut self, tensors: &HashMap<String, Tensor>) -> Result<()>;
}

fn ckpt_err(path: &Path, message: impl std::fmt::Display) -> Error {
    Error::Checkpoint(format!("{}: {message}", path.display()))
}

/// Writes the model, the optimiser (if any) and the position to `path` atomically.
pub fn save(
    path: &Path,
    vs: &nn::VarStore,
    optim: Option<&dyn OptimizerState>,
    pos: &Position,
) -> Result<()> {
    let mut named: Vec<(String, Tensor)> = vs
        .variables()
        .into_iter()
        .map(|(k, v)| {
            (
                format!("{MODEL_PREFIX}{k}"),
                v.detach().to_device(tch::Device::Cpu),
            )
        })
        .collect();
    if let Some(s) = optim {
        named.extend(
            s.state()
                .into_iter()
                .map(|(k, v)| (k, v.to_device(tch::Device::Cpu))),
        );
    }
    let scalar_i = |v: u64| Tensor::from_slice(&[v as i64]);
    named.push(("state.epoch".into(), scalar_i(pos.epoch)));
    named.push(("state.batch".into(), scalar_i(pos.batch)));
    named.push(("state.step".into(), scalar_i(pos.step)));
    named.push(("state.best_epoch".into(), scalar_i(pos.best_epoch)));
    // −1: no validation yet.
    named.push((
        "state.best_step".into(),
        Tensor::from_slice(&[pos.best_step.map_or(-1, |s| s as i64)]),
    ));
    named.push((
        "state.best_score".into(),
        Tensor::from_slice(&[pos.best_score]),
    ));
    named.sort_by(|a, b| a.0.cmp(&b.0));
    let sum = checksum(named.iter().map(|(k, v)| (k, v)))?;
    named.push((CHECKSUM.into(), Tensor::from_slice(&sum)));
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir).map_err(|e| ckpt_err(dir, e))?;
    }
    let tmp = PathBuf::from(format!("{}.tmp", path.display()));
    Tensor::write_safetensors(&named, &tmp).map_err(|e| ckpt_err(&tmp, e))?;
    std::fs::rename(&tmp, path).map_err(|e| ckpt_err(path, e))
}

/// Reads a checkpoint's tensors by name.
fn read(path: &Path) -> Result<HashMap<String, Tensor>> {
    if !path.is_file() {
        return Err(ckpt_err(path, "no such checkpoint file"));
    }
    let t: HashMap<String, Tensor> = Tensor::read_safetensors(path)
        .map_err(|e| ckpt_err(path, e))?
        .into_iter()
        .collect();
    // Checkpoints written before the checksum existed are read as they are.
    if let Some(stored) = t.get(CHECKSUM) {
        let mut rest: Vec<(&String, &Tensor)> = t.iter().filter(|(k, _)| *k != CHECKSUM).collect();
        rest.sort_by(|a, b| a.0.cmp(b.0));
        if Vec::<u8>::try_from(stored)? != checksum(rest)? {
            return Err(ckpt_err(
                path,
                "its tensors do not match its own checksum (state.sha256): the file changed \
                 after it was written",
            ));
        }
    }
    Ok(t)
}

/// Loads the model variables of `path` into `vs` (every variable must be present with its
/// shape) and returns the stored position; restores the optimiser's buffers when given.
pub fn load(
    path: &Path,
    vs: &nn::VarStore,
    optim: Option<&mut dyn OptimizerState>,
) -> Result<Position> {
    let t = read(path)?;
    let _guard = tch::no_grad_guard();
    for (name, mut var) in vs.variables() {
        let key = format!("{MODEL_PREFIX}{name}");
        let src = t
            .get(&key)
            .ok_or_else(|| ckpt_err(path, format!("no tensor `{key}` (another model config?)")))?;
        if src.size() != var.size() {
            return Err(ckpt_err(
                path,
                format!(
                    "`{key}` is {:?}, the model's is {:?} (another model config?)",
                    src.size(),
                    var.size()
                ),
            ));
        }
        var.copy_(&src.to_kind(var.kind()).to_device(var.device()));
    }
    if let Some(s) = optim {
        let prefix = s.prefix();
        let moved: HashMap<String, Tensor> = t
            .iter()
            .filter(|(k, _)| k.starts_with(prefix))
            .map(|(k, v)| (k.clone(), v.shallow_clone()))
            .collect();
        s.load_state(&moved).map_err(|e| ckpt_err(path, e))?;
    }
    let int = |k: &str| -> Result<u64> {
        let v = t
            .get(k)
            .ok_or_else(|| ckpt_err(path, format!("no `{k}`")))?
            .to_kind(Kind::Int64)
            .int64_value(&[0]);
        u64::try_from(v).map_err(|_| ckpt_err(path, format!("`{k}` is negative")))
    };
    let best_score = t
        .get("state.best_score")
        .ok_or_else(|| ckpt_err(path, "no `state.best_score`"))?
        .double_value(&[0]);
    let best_epoch = int("state.best_epoch")?;
    let best_step = match t.get("state.best_step") {
        Some(v) => u64::try_from(v.to_kind(Kind::Int64).int64_value(&[0])).ok(),
        // Checkpoints written before `best_step` existed: stage 2 kept the best update in
        // `best_epoch`, stages 1 and 3 the best epoch (0: none yet); only "is there a best"
        // matters for them.
        None => (best_epoch > 0 || best_score != -1.0).then_some(best_epoch),
    };
    Ok(Position {
        epoch: int("state.epoch")?,
        batch: int("state.batch")?,
        step: int("state.step")?,
        best_score,
        best_epoch,
        best_step,
    })
}

/// A trained network with its run: what `evr predict`, stage 2 (the frozen perception) and the
/// rollouts load.
pub struct Trained<C, N> {
    /// The network's variables.
    pub vs: nn::VarStore,
    /// The network.
    pub net: N,
    /// The config of its run (`config.json`).
    pub config: C,
    /// The checkpoint file loaded.
    pub checkpoint: PathBuf,
    /// Its run directory.
    pub run: RunDir,
}

/// Loads the network of `path` (a checkpoint file, or a run directory: its best checkpoint):
/// the run's `config.json` through `load_config`, the network through `build`, then the
/// weights.
pub fn load_trained<C, N>(
    path: &Path,
    device: tch::Device,
    load_config: impl FnOnce(&Path) -> Result<C>,
    build: impl FnOnce(&nn::VarStore, &C) -> Result<N>,
) -> Result<Trained<C, N>> {
    let checkpoint = RunDir::checkpoint_named(path);
    let run = RunDir::of_checkpoint(&checkpoint)
        .filter(|r| r.config_file().is_file())
        .ok_or_else(|| Error::Data {
            path: checkpoint.clone(),
            message: "no config.json in the run directory of this checkpoint (RUN/checkpoints/…)"
                .into(),
        })?;
    // A run of another kind fails on its config's first foreign field (a policy's) or, its
    // config being a model config, on the first tensor the model has and it lacks (stage 0's):
    // say which kind it is.
    let kind = |e: Error, kind: &str| Error::Data {
        path: checkpoint.clone(),
        message: format!("the checkpoint of {kind}, not one this command loads ({e})"),
    };
    let stage0 = |e: Error| {
        if crate::pretrain::is_pretrain_run(run.root()) {
            kind(
                e,
                "a stage-0 run (its backbone.safetensors is for --weights)",
            )
        } else {
            e
        }
    };
    let other = |e: Error| {
        if crate::policy::reinforce::is_policy_run(run.root()) {
            kind(e, "a policy run (stage 2)")
        } else {
            stage0(e)
        }
    };
    let config = load_config(&run.config_file()).map_err(other)?;
    let vs = nn::VarStore::new(device);
    let net = crate::init::with_generator(None, || build(&vs, &config))?;
    load(&checkpoint, &vs, None).map_err(stage0)?;
    Ok(Trained {
        vs,
        net,
        config,
        checkpoint,
        run,
    })
}
