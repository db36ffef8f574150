//! The frozen trunk's outputs, computed once per episode and reused by every later epoch:
//! with `freeze_at` 4 (stage 0's trunk kept as it is) the C4 maps of an episode's frames are a
//! function of the frames alone, so the trunk's forward pass — most of a step's arithmetic at
//! ci size — runs once per episode instead of once per epoch. Each episode's maps are computed
//! alone ([`TemporalMaskRcnn::trunk_c4`]), so they do not depend on the batch they first came
//! in, and a run resumed with an empty cache computes the same maps an uninterrupted run kept.
use crate::Result;
use crate::data::Batch;
use crate::model::TemporalMaskRcnn;
use crate::model::config::InputConfig;
use std::collections::HashMap;
use tch::{Device, Tensor};

/// C4 maps [S,C4,h,w] by episode (index into the loader's index).
#[derive(Debug, Default)]
pub struct C4Cache {
    maps: HashMap<usize, Tensor>,
    /// Episodes whose maps were computed.
    pub computed: u64,
    /// Episode rows served from the cache.
    pub reused: u64,
}

impl C4Cache {
    /// The maps [n,S,C4,h,w] of rows `start..start+n` of `batch`, computing those not seen yet.
    pub fn rows(
        &mut self,
        model: &TemporalMaskRcnn,
        batch: &Batch,
        input: &InputConfig,
        device: Device,
        start: usize,
        n: usize,
    ) -> Result<Tensor> {
        let mut rows = Vec::with_capacity(n);
        for i in start..start + n {
            let episode = batch.meta[i].episode;
            if let Some(t) = self.maps.get(&episode) {
                self.reused += 1;
                rows.push(t.shallow_clone());
                continue;
            }
            let frames = batch.input_frames_of(i, 1, input, device)?.squeeze_dim(0);
            let c4 = model.trunk_c4(&frames)?;
            self.computed += 1;
            self.maps.insert(episode, c4.shallow_clone());
            rows.push(c4);
        }
        Ok(Tensor::stack(&rows, 0))
    }

    /// Bytes the cached maps hold.
    pub fn bytes(&self) -> u64 {
        self.maps
            .values()
            .map(|t| (t.numel() * t.kind().elt_size_in_bytes()) as u64)
            .sum()
    }
}
