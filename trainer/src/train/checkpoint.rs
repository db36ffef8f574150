//! Checkpoints: one safetensors file per checkpoint holding the model's variables
//! (`model.<name>`, BatchNorm statistics included), the optimiser's buffers (SGD momentum
//! `sgd.momentum.<name>`, RMSProp `rmsprop.square_avg.<name>`, …) and the position in training
//! (`state.*` scalars). Written to a
//! `.tmp` file and renamed, so a kill leaves the previous checkpoint intact.
//!
//! No random-number state is stored because training draws none from a stream that outlives a
//! step: the loader's order is a function of (seed, epoch), stage 2 draws its actions from a
//! stream derived from (seed, update), the models are initialised once from the seed, and they
//! have no dropout. The position is therefore all a resumed run needs.
use crate::{Error, Result};
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use tch::{Kind, Tensor, nn};

const MODEL_PREFIX: &str = "model.";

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
}

impl Position {
    /// The start of training.
    pub const START: Position = Position {
        epoch: 0,
        batch: 0,
        step: 0,
        best_score: -1.0,
        best_epoch: 0,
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
    named.push((
        "state.best_score".into(),
        Tensor::from_slice(&[pos.best_score]),
    ));
    named.sort_by(|a, b| a.0.cmp(&b.0));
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
    Ok(Tensor::read_safetensors(path)
        .map_err(|e| ckpt_err(path, e))?
        .into_iter()
        .collect())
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
    Ok(Position {
        epoch: int("state.epoch")?,
        batch: int("state.batch")?,
        step: int("state.step")?,
        best_score,
        best_epoch: int("state.best_epoch")?,
    })
}
