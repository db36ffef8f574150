//! The policy network (paper §3.2): [I^b, I_0, I_t] → four {5×5 conv, BatchNorm, ReLU, 2×2
//! max-pool} blocks → features, concatenated with an embedding of a_{t−1} → one-layer GRU →
//! linear → logits over the six actions. Variables live under `policy.*`.
use super::config::PolicyConfig;
use crate::model::pool::{max_pool2d, relu_pooled};
use crate::{Error, Result};
use evr_core::actions::Action;
use tch::nn::{Module, ModuleT, RNN};
use tch::{Kind, Tensor, nn};

/// Number of actions.
pub const ACTIONS: i64 = Action::COUNT as i64;
/// The embedding index of "no previous action" (the first step).
pub const START: i64 = ACTIONS;
/// Input channels: I^b (1), I_0 (3), I_t (3).
pub const CHANNELS: i64 = 7;

/// The network.
#[derive(Debug)]
pub struct PolicyNet {
    cfg: PolicyConfig,
    blocks: Vec<(nn::Conv2D, nn::BatchNorm)>,
    embed: nn::Embedding,
    gru: nn::GRU,
    head: nn::Linear,
}

/// The recurrent state of B episodes: the GRU's hidden units and the previous actions.
#[derive(Debug)]
pub struct PolicyState {
    /// GRU state [1,B,hidden].
    pub hidden: nn::GRUState,
    /// a_{t−1} per episode [B] (Int64; [`START`] before the first action).
    pub prev: Tensor,
}

impl PolicyNet {
    /// Builds the network in `vs` (random init).
    pub fn new(vs: &nn::VarStore, cfg: &PolicyConfig) -> Result<PolicyNet> {
        let (c, h, w) = cfg.feature_size().ok_or_else(|| Error::InvalidConfig {
            config: "policy",
            message: format!("field `input`: {:?} is too small", cfg.input),
        })?;
        let root = vs.root() / "policy";
        let mut blocks = Vec::with_capacity(4);
        let mut cin = CHANNELS;
        for (i, &cout) in cfg.channels.iter().enumerate() {
            let p = &root / format!("block{i}");
            let conv = nn::conv2d(&p / "conv", cin, cout, cfg.kernel, Default::default());
            // tch initialises BatchNorm scales U(0,1); torch uses 1.
            let bn = nn::batch_norm2d(
                &p / "bn",
                cout,
                nn::BatchNormConfig {
                    ws_init: nn::Init::Const(1.0),
                    ..Default::default()
                },
            );
            blocks.push((conv, bn));
            cin = cout;
        }
        let embed = nn::embedding(
            &root / "action_embedding",
            ACTIONS + 1,
            cfg.action_embedding,
            Default::default(),
        );
        let gru = nn::gru(
            &root / "gru",
            c * h * w + cfg.action_embedding,
            cfg.gru_hidden,
            Default::default(),
        );
        let head = nn::linear(&root / "head", cfg.gru_hidden, ACTIONS, Default::default());
        Ok(PolicyNet {
            cfg: cfg.clone(),
            blocks,
            embed,
            gru,
            head,
        })
    }

    /// The config the network was built from.
    pub fn config(&self) -> &PolicyConfig {
        &self.cfg
    }

    /// The state before the first action of `batch` episodes.
    pub fn init_state(&self, batch: i64, device: tch::Device) -> PolicyState {
        PolicyState {
            hidden: self.gru.zero_state(batch),
            prev: Tensor::full([batch], START, (Kind::Int64, device)),
        }
    }

    /// Logits [B,6] for observations [B,7,h,w] (at the config's input size) and the new
    /// state. `train` uses batch statistics in BatchNorm (and updates the running ones).
    pub fn step(
        &self,
        obs: &Tensor,
        state: &PolicyState,
        train: bool,
    ) -> Result<(Tensor, nn::GRUState)> {
        let s = obs.size();
        let want = [CHANNELS, self.cfg.input.height, self.cfg.input.width];
        if s.len() != 4 || s[1..] != want {
            return Err(Error::Shape(format!(
                "policy observation is {s:?}, want [B, {}, {}, {}]",
                want[0], want[1], want[2]
            )));
        }
        // The convolutions stay on contiguous activations: channels-last ones round
        // differently, and the ci config's REINFORCE run is sensitive to that (it collapsed
        // onto another action, docs/training.md), for no measurable gain in `evr bench env`
        // since the environment stopped re-creating oneDNN's primitives. Only the pooling goes
        // through channels-last, which is exact (and at inference the ReLU follows it).
        let mut x = obs.shallow_clone();
        for (conv, bn) in &self.blocks {
            let y = bn.forward_t(&conv.forward(&x), train);
            x = relu_pooled(&y, |t| max_pool2d(t, 2, 2, 0));
        }
        let x = Tensor::cat(&[x.flatten(1, -1), self.embed.forward(&state.prev)], 1);
        let hidden = self.gru.step(&x, &state.hidden);
        let logits = self.head.forward(&hidden.value().squeeze_dim(0));
        Ok((logits, hidden))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tch::Device;

    /// The fixture policy from `seed` and `batch` random observations at its input size.
    fn fixture_net(seed: i64, batch: i64) -> (nn::VarStore, PolicyNet, Tensor) {
        let cfg = crate::policy::config::fixture();
        tch::manual_seed(seed);
        let vs = nn::VarStore::new(Device::Cpu);
        let net = PolicyNet::new(&vs, &cfg).unwrap();
        let obs = Tensor::rand(
            [batch, 7, cfg.input.height, cfg.input.width],
            (Kind::Float, Device::Cpu),
        );
        (vs, net, obs)
    }

    #[test]
    fn logits_have_the_actions_shape_and_depend_on_the_previous_action() {
        let (_vs, net, obs) = fixture_net(0, 3);
        let cfg = net.config().clone();
        let st = net.init_state(3, Device::Cpu);
        let (logits, h) = net.step(&obs, &st, false).unwrap();
        assert_eq!(logits.size(), [3, ACTIONS]);
        assert_eq!(h.value().size(), [1, 3, cfg.gru_hidden]);
        let other = PolicyState {
            hidden: nn::GRUState(st.hidden.value().copy()),
            prev: Tensor::from_slice(&[0i64, 1, 2]),
        };
        let (logits2, _) = net.step(&obs, &other, false).unwrap();
        assert!(!logits.allclose(&logits2, 1e-6, 1e-6, false));
        let bad = Tensor::zeros(
            [3, 6, cfg.input.height, cfg.input.width],
            (Kind::Float, Device::Cpu),
        );
        assert!(net.step(&bad, &st, false).is_err());
    }

    #[test]
    fn logits_do_not_depend_on_the_callers_thread_count() {
        // `play` runs the policy single-threaded while the env's workers perceive
        // (`VecEnv::step_then`), and with the process's count otherwise.
        let (_vs, net, obs) = fixture_net(3, 8);
        let st = net.init_state(8, Device::Cpu);
        for train in [false, true] {
            let before = tch::get_num_threads().max(2);
            assert!(crate::device::ops_threads_here(before));
            let (a, ha) = net.step(&obs, &st, train).unwrap();
            assert!(crate::device::single_threaded_ops_here());
            let (b, hb) = net.step(&obs, &st, train).unwrap();
            crate::device::ops_threads_here(before);
            assert!(
                a.equal(&b) && ha.value().equal(&hb.value()),
                "train {train}"
            );
        }
    }
}
