//! The aligned fusion's depth head: the target's depth in frame 0 (metres along the optical
//! axis) from frame 0's C4 features in b_0 and b_0's geometry. The warp of later frames
//! ([`super::align::warp`]) puts the target's plane at that depth.
//!
//! The geometric inputs carry the cues a pinhole camera at a known height gives: where b_0 sits
//! in the image, how large it is, and the ground-contact depth h·f_y / (y₁ − c_y) of its bottom
//! edge (exact when the bottom edge is where the object meets the floor; the features say when
//! it is not, e.g. an occluded bottom).
use super::align::Intrinsics;
use tch::nn::{self, Module};
use tch::{Kind, Tensor};

/// Geometric inputs per box.
pub const GEOMETRY: i64 = 5;

/// Hidden width of the head's MLP.
const HIDDEN: i64 = 64;

/// The initial log-depth (the output bias): log 2.5 m, about the middle of the spawn range.
const LOG_DEPTH_INIT: f64 = 0.916;

/// Two linear layers from pooled RoI features and b_0's geometry to log depth.
#[derive(Debug)]
pub struct DepthHead {
    fc1: nn::Linear,
    fc2: nn::Linear,
}

impl DepthHead {
    /// The head at `p` (the model uses `depth`) reading `channels` RoI channels.
    pub fn new(p: &nn::Path, channels: i64) -> DepthHead {
        let fc2 = nn::linear(
            p / "fc2",
            HIDDEN,
            1,
            nn::LinearConfig {
                ws_init: nn::Init::Randn {
                    mean: 0.0,
                    stdev: 0.001,
                },
                bs_init: Some(nn::Init::Const(LOG_DEPTH_INIT)),
                bias: true,
            },
        );
        DepthHead {
            fc1: nn::linear(p / "fc1", channels + GEOMETRY, HIDDEN, Default::default()),
            fc2,
        }
    }

    /// Log depth [N] from RoI features [N,C,s,s] of b_0 in frame 0 and `geometry` [N,5]
    /// ([`geometry`]).
    pub fn log_depth(&self, rois: &Tensor, geometry: &Tensor) -> Tensor {
        let pooled = rois.mean_dim([2i64, 3].as_slice(), false, rois.kind());
        let x = Tensor::cat(&[pooled, geometry.to_kind(rois.kind())], 1);
        self.fc2
            .forward(&self.fc1.forward(&x).relu())
            .squeeze_dim(1)
    }
}

/// The geometric inputs of boxes `b0` [N,4] (model-input pixels): centre and log size relative
/// to the image, and the log of the ground-contact depth of the bottom edge (a bottom edge at
/// or above the horizon is clamped to 10 px below it).
pub fn geometry(
    b0: &Tensor,
    k: &Intrinsics,
    width: i64,
    height: i64,
    camera_height_m: f64,
) -> Tensor {
    let b0 = b0.to_kind(Kind::Float);
    let (x0, y0, x1, y1) = (
        b0.select(1, 0),
        b0.select(1, 1),
        b0.select(1, 2),
        b0.select(1, 3),
    );
    let (w, h) = (width as f64, height as f64);
    let cx = (&x0 + &x1) / (2.0 * w) - 0.5;
    let cy = (&y0 + &y1) / (2.0 * h) - 0.5;
    let lw = ((&x1 - &x0).clamp_min(1.0) / w).log();
    let lh = ((&y1 - &y0).clamp_min(1.0) / h).log();
    let below = (y1 - k.cy).clamp_min(10.0);
    let ground = (below.reciprocal() * (camera_height_m * k.fy)).log();
    Tensor::stack(&[cx, cy, lw, lh, ground], 1)
}

/// The depth head's loss: smooth-L1 (β 0.1) between log depths, mean over boxes.
pub fn loss(log_depth: &Tensor, depth_m: &Tensor) -> Tensor {
    let target = depth_m
        .to_kind(Kind::Float)
        .clamp(super::align::DEPTH_RANGE.0, super::align::DEPTH_RANGE.1)
        .log();
    log_depth
        .to_kind(Kind::Float)
        .smooth_l1_loss(&target, tch::Reduction::Mean, 0.1)
}

#[cfg(test)]
mod tests {
    use super::*;
    use tch::Device;

    #[test]
    fn the_ground_cue_is_the_pinhole_depth_of_the_bottom_edge() {
        let k = Intrinsics::of(60.0, (200, 160), 120, 96);
        // An object on the floor 3 m ahead: its bottom edge h·f/d below the principal point.
        let y1 = k.cy + 1.2 * k.fy / 3.0;
        let b = Tensor::from_slice(&[50.0f32, 40.0, 70.0, y1 as f32]).view([1, 4]);
        let g = geometry(&b, &k, 120, 96, 1.2);
        assert_eq!(g.size(), vec![1, GEOMETRY]);
        let ground = g.double_value(&[0, 4]).exp();
        assert!((ground - 3.0).abs() < 1e-3, "{ground}");
        // A bottom edge above the horizon stays finite.
        let b = Tensor::from_slice(&[50.0f32, 10.0, 70.0, 20.0]).view([1, 4]);
        assert!(
            geometry(&b, &k, 120, 96, 1.2)
                .isfinite()
                .all()
                .int64_value(&[])
                == 1
        );
    }

    #[test]
    fn a_fresh_head_starts_near_the_middle_of_the_range() {
        let vs = nn::VarStore::new(Device::Cpu);
        let head = DepthHead::new(&(vs.root() / "depth"), 8);
        let rois = Tensor::randn([4, 8, 7, 7], (Kind::Float, Device::Cpu));
        let g = Tensor::zeros([4, GEOMETRY], (Kind::Float, Device::Cpu));
        let d = head.log_depth(&rois, &g).exp();
        assert_eq!(d.size(), vec![4]);
        assert!((d - 2.5).abs().max().double_value(&[]) < 0.1);
    }
}
