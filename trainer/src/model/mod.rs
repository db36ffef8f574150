//! Temporal Mask R-CNN (spec §7): ResNet to C4, a conv-GRU over steps, RoIAlign of b_0 on the
//! fused map, a res5 head with class, amodal box and amodal mask outputs (`docs/model.md`).
//!
//! Every step predicts the *first* frame's target: b_0 is its box in frame 0 and the targets
//! (class, amodal box, amodal mask) are frame 0's, whatever the agent saw since. Boxes are in
//! model-input pixel coordinates (the frames as handed to the model, `input.width × height`),
//! exclusive ends, and may leave the image.

pub mod align;
pub mod backbone;
pub mod box_coder;
pub mod config;
pub mod conv_gru;
pub mod depth;
pub mod flops;
pub mod heads;
pub mod loss;
pub mod masks;
pub mod pool;
pub mod roi;

use crate::precision::Precision;
use crate::{Error, Result};
use align::{Intrinsics, MOTION_DIMS};
use backbone::{LoadReport, ResNetC4};
use box_coder::BoxCoder;
use config::{FusionConfig, InputConfig, ModelConfig};
use conv_gru::ConvGru;
use depth::DepthHead;
use evr_core::canvas::Canvas;
use evr_core::categories::Category;
use heads::{Res5Head, select_class};
use loss::{HeadOutputs, Losses};
use roi::RoiAlign;
use std::path::Path;
use tch::{Device, Kind, Tensor, nn};

/// Number of target classes (the generator's categories).
pub const CLASSES: i64 = Category::COUNT as i64;

/// C4 stride: the RoIAlign spatial scale is its inverse.
pub const C4_STRIDE: f64 = 16.0;

/// Training targets of B episodes (frame 0's target, the same for every step).
#[derive(Debug)]
pub struct Targets {
    /// Category index [B] (Int64), `Category::index`.
    pub class: Tensor,
    /// Amodal box [B,4] in input pixel coordinates (may leave the image).
    pub amodal_box: Tensor,
    /// Amodal mask cropped to the amodal box [B,M,M] in {0,1} ([`masks::crop_mask_targets`]).
    pub mask: Tensor,
    /// The target's depth in frame 0 [B] (metres along the optical axis,
    /// [`align::target_depth`]): the aligned fusion's depth-head target.
    pub depth: Tensor,
}

impl Targets {
    /// Rows `start .. start + n` (a micro-batch's targets; views, no copy).
    pub fn narrow(&self, start: i64, n: i64) -> Targets {
        Targets {
            class: self.class.narrow(0, start, n),
            amodal_box: self.amodal_box.narrow(0, start, n),
            mask: self.mask.narrow(0, start, n),
            depth: self.depth.narrow(0, start, n),
        }
    }
}

/// The motion of B episodes' S frames relative to their frame 0, [B,S,3]
/// ([`align::MOTION_DIMS`]): zeros for a path that stands still (the replicated first frame).
pub fn still(b: i64, steps: i64) -> Tensor {
    Tensor::zeros([b, steps, MOTION_DIMS], (Kind::Float, Device::Cpu))
}

/// What [`TemporalMaskRcnn::forward_train`] returns.
#[derive(Debug)]
pub struct TrainOutput {
    /// The loss terms; `losses.total` is what to backpropagate.
    pub losses: Losses,
    /// Class logits [B,S,classes] of the steps in the loss (detached), for train accuracy.
    pub class_logits: Tensor,
    /// The aligned fusion's depth loss (unweighted, detached; part of `losses.total`).
    pub depth_loss: Option<Tensor>,
}

/// Recurrent state of the incremental API: the conv-GRU's fused map.
#[derive(Debug)]
pub struct State {
    /// Fused map [B,hidden,h,w].
    pub hidden: Tensor,
    /// Frames seen so far.
    pub steps: usize,
    /// The aligned fusion's depth of the target plane [B] (metres): estimated from frame 0 at
    /// the first step unless set before it (the oracle's true depth).
    pub depth: Option<Tensor>,
}

/// The prediction after a step, for frame 0's target.
#[derive(Debug)]
pub struct Prediction {
    /// Class probabilities [B,classes].
    pub class_probs: Tensor,
    /// Amodal box [B,4] in input pixel coordinates (of the predicted class's regressor).
    pub amodal_box: Tensor,
    /// Amodal mask probabilities [B,M,M] in `amodal_box` coordinates (predicted class's
    /// channel); [`masks::paste_masks`] puts them on the canvas.
    pub mask_probs: Tensor,
    /// The aligned fusion's depth of the target plane [B] (metres) the episode is warped at:
    /// the depth head's estimate from frame 0, or the depth given (None: the paper's fusion).
    pub depth: Option<Tensor>,
}

/// A prediction at the resolution of the shards' images, for the evaluator.
#[derive(Debug)]
pub struct CanvasPrediction {
    /// Amodal box [B,4] in pixel coordinates of the canvas's image (may leave it, as the shards'
    /// amodal boxes do).
    pub amodal_box: Tensor,
    /// Amodal mask probabilities [B, H+2b, W+2b] on the canvas (threshold 0.5).
    pub mask_probs: Tensor,
}

impl Prediction {
    /// Scales the box from the model input (`input`) to `canvas`'s image and pastes the mask.
    pub fn on_canvas(&self, input: &InputConfig, canvas: &Canvas) -> Result<CanvasPrediction> {
        let sx = canvas.width as f64 / input.width as f64;
        let sy = canvas.height as f64 / input.height as f64;
        let scale = Tensor::from_slice(&[sx as f32, sy as f32, sx as f32, sy as f32])
            .to_device(self.amodal_box.device())
            .view([1, 4]);
        let amodal_box = self.amodal_box.to_kind(Kind::Float) * scale;
        let mask_probs = masks::paste_masks(&self.mask_probs, &amodal_box, canvas)?;
        Ok(CanvasPrediction {
            amodal_box,
            mask_probs,
        })
    }
}

/// The Temporal Mask R-CNN; variables live in the VarStore given to [`TemporalMaskRcnn::new`]
/// under `backbone.*`, `gru.*` and `head.*`.
#[derive(Debug)]
pub struct TemporalMaskRcnn {
    cfg: ModelConfig,
    backbone: ResNetC4,
    gru: ConvGru,
    head: Res5Head,
    coder: BoxCoder,
    roi: RoiAlign,
    aligned: Option<Aligned>,
    device: Device,
    precision: Precision,
}

/// The aligned fusion's parts: the depth head, the camera, the loss weight, the fused map's
/// resolution and the RoIAlign of the C4 map the depth head reads.
#[derive(Debug)]
struct Aligned {
    head: DepthHead,
    k: Intrinsics,
    camera_height_m: f64,
    depth_weight: f64,
    up: i64,
    c4_roi: RoiAlign,
}

/// The config's RoIAlign on a map of `spatial_scale` cells per input pixel.
fn roi_align(cfg: &ModelConfig, spatial_scale: f64) -> RoiAlign {
    RoiAlign {
        output_size: cfg.roi.output_size,
        spatial_scale,
        sampling_ratio: cfg.roi.sampling_ratio,
        aligned: cfg.roi.aligned,
    }
}

fn shape_err<T>(what: &str, got: &Tensor, want: &str) -> Result<T> {
    Err(Error::Shape(format!(
        "{what} is {:?} {:?}, want {want}",
        got.size(),
        got.kind()
    )))
}

impl TemporalMaskRcnn {
    /// Builds the model in `vs` (random init) and freezes `backbone.freeze_at` stages.
    pub fn new(vs: &nn::VarStore, cfg: &ModelConfig) -> Result<TemporalMaskRcnn> {
        cfg.validate().map_err(|message| Error::InvalidConfig {
            config: "model",
            message,
        })?;
        let root = vs.root();
        let backbone = ResNetC4::new(&(&root / "backbone"), cfg);
        let aligned = match cfg.fusion {
            FusionConfig::Paper => None,
            FusionConfig::Aligned {
                hfov_deg,
                camera_height_m,
                depth_weight,
                upsample,
            } => Some(Aligned {
                head: DepthHead::new(&(&root / "depth"), backbone.out_channels),
                // Square pixels on the model input: `check_camera` refuses data whose image
                // has another aspect than the input.
                k: Intrinsics::of(
                    hfov_deg,
                    (cfg.input.width as u32, cfg.input.height as u32),
                    cfg.input.width,
                    cfg.input.height,
                ),
                camera_height_m,
                depth_weight,
                up: i64::from(upsample),
                c4_roi: roi_align(cfg, 1.0 / C4_STRIDE),
            }),
        };
        // The heads pool the fused map, `upsample` times finer than C4 in the aligned fusion.
        let fused_scale = aligned.as_ref().map_or(1.0, |a| a.up as f64) / C4_STRIDE;
        // The aligned fusion adds a validity channel to the GRU's input (`align::warp`).
        let gru_in = backbone.out_channels + i64::from(aligned.is_some());
        let gru = ConvGru::new(
            &(&root / "gru"),
            gru_in,
            cfg.gru.hidden,
            cfg.gru.kernel,
            cfg.gru.update_bias,
        );
        let head = Res5Head::new(&(&root / "head"), cfg, cfg.gru.hidden, CLASSES);
        let model = TemporalMaskRcnn {
            cfg: cfg.clone(),
            backbone,
            gru,
            head,
            coder: BoxCoder::new(cfg.box_coder.weights),
            roi: roi_align(cfg, fused_scale),
            aligned,
            device: vs.device(),
            precision: Precision::Fp32,
        };
        model.freeze(vs);
        Ok(model)
    }

    /// Runs the forward passes in `precision` from now on (fp32 after [`TemporalMaskRcnn::new`]).
    pub fn set_precision(&mut self, precision: Precision) {
        self.precision = precision;
    }

    /// The precision of the forward passes.
    pub fn precision(&self) -> Precision {
        self.precision
    }

    /// The config the model was built from.
    pub fn config(&self) -> &ModelConfig {
        &self.cfg
    }

    /// (Re)applies `freeze_at`: those trunk variables stop requiring gradients, so optimisers
    /// skip them. Call again after `VarStore::unfreeze`.
    pub fn freeze(&self, vs: &nn::VarStore) {
        let prefixes: Vec<String> = ResNetC4::frozen_prefixes(self.cfg.backbone.freeze_at)
            .into_iter()
            .map(|p| format!("backbone.{p}"))
            .collect();
        for (name, t) in vs.variables() {
            if prefixes.iter().any(|p| name.starts_with(p)) {
                let _ = t.set_requires_grad(false);
            }
        }
    }

    /// Loads a torchvision-named ResNet safetensors file into the trunk (and res5 when present).
    pub fn load_backbone(&self, vs: &nn::VarStore, path: &Path) -> Result<LoadReport> {
        let r = backbone::load_torchvision(vs, path)?;
        self.freeze(vs);
        Ok(r)
    }

    fn check_frames(&self, what: &str, t: &Tensor, lead: usize) -> Result<()> {
        let s = t.size();
        let (h, w) = (self.cfg.input.height, self.cfg.input.width);
        let ok = s.len() == lead + 3
            && s[lead..] == [3, h, w]
            && matches!(
                t.kind(),
                Kind::Float | Kind::Double | Kind::Half | Kind::BFloat16
            );
        if !ok {
            let dims = if lead == 2 { "[B,T+1," } else { "[B," };
            return shape_err(what, t, &format!("{dims}3,{h},{w}] float in [0,1]"));
        }
        Ok(())
    }

    fn check_boxes(what: &str, t: &Tensor, b: i64) -> Result<()> {
        if t.size() != [b, 4] || !t.is_floating_point() {
            return shape_err(what, t, &format!("[{b},4] float"));
        }
        Ok(())
    }

    /// Fused maps → class logits, deltas (b_0 RoIs) and mask logits (`mask_boxes` RoIs).
    fn heads(
        &self,
        fused: &Tensor,
        b0: &Tensor,
        mask_boxes: &Tensor,
        train: bool,
    ) -> Result<HeadOutputs> {
        let rois = self.roi.apply(fused, b0, None)?;
        let (class_logits, box_deltas) = self.head.box_outputs(&self.head.res5(&rois, train));
        let mrois = self.roi.apply(fused, mask_boxes, None)?;
        let mask_logits = self.head.mask_logits(&self.head.res5(&mrois, train));
        Ok(HeadOutputs {
            class_logits,
            box_deltas,
            mask_logits,
        })
    }

    /// Losses of frames [B,T+1,3,H,W] (RGB in [0,1]) with frame-0 boxes `b0` [B,4]. `train`
    /// selects batch statistics (false for validation losses). The mask branch pools the GT
    /// amodal box, as Mask R-CNN trains its mask head on GT-matched boxes.
    pub fn forward_train(
        &self,
        frames: &Tensor,
        motion: &Tensor,
        b0: &Tensor,
        targets: &Targets,
        train: bool,
    ) -> Result<TrainOutput> {
        self.check_frames("frames", frames, 2)?;
        let s = frames.size();
        let (b, steps) = (s[0], s[1]);
        self.check_targets(b, steps, b0, targets)?;
        Self::check_motion(motion, &[b, steps])?;
        let frames = frames.to_device(self.device);
        let (h, w) = (self.cfg.input.height, self.cfg.input.width);
        self.losses_on(motion, b0, targets, train, || {
            // One backbone pass over all B·(T+1) frames (BatchNorm statistics over all of them).
            let x = backbone::normalize(&frames.reshape([b * steps, 3, h, w]));
            self.backbone.forward(&x, train)
        })
    }

    /// Whether the whole trunk (stem to res4) is frozen (`freeze_at` 4): its C4 maps are then
    /// a function of the frames alone, which [`TemporalMaskRcnn::trunk_c4`] computes once and
    /// [`TemporalMaskRcnn::forward_train_c4`] trains on.
    pub fn trunk_frozen(&self) -> bool {
        self.cfg.backbone.freeze_at >= 4
    }

    /// The C4 maps [S,C4,h,w] of one episode's frames [S,3,H,W] (running statistics, no
    /// gradient): one episode at a time, so a map does not depend on the batch it came in.
    pub fn trunk_c4(&self, frames: &Tensor) -> Result<Tensor> {
        self.check_frames("frames", frames, 1)?;
        let _g = tch::no_grad_guard();
        let c4 = self.precision.run(self.device, || self.features(frames))?;
        Ok(c4.to_kind(Kind::Float))
    }

    /// [`TemporalMaskRcnn::forward_train`] from C4 maps [B,S,C4,h,w] that the frozen trunk
    /// made ([`TemporalMaskRcnn::trunk_c4`]): the same losses without running it again.
    pub fn forward_train_c4(
        &self,
        c4: &Tensor,
        motion: &Tensor,
        b0: &Tensor,
        targets: &Targets,
        train: bool,
    ) -> Result<TrainOutput> {
        if !self.trunk_frozen() {
            return Err(Error::Shape(
                "C4 maps stand in for the trunk only when it is frozen (freeze_at 4)".into(),
            ));
        }
        let s = c4.size();
        let (h, w) = self.cfg.c4_size();
        let c = self.backbone.out_channels;
        if s.len() != 5 || s[2..] != [c, h, w] {
            return shape_err("c4", c4, &format!("[B,S,{c},{h},{w}]"));
        }
        let (b, steps) = (s[0], s[1]);
        self.check_targets(b, steps, b0, targets)?;
        Self::check_motion(motion, &[b, steps])?;
        let c4 = c4.to_device(self.device);
        self.losses_on(motion, b0, targets, train, || {
            c4.reshape([b * steps, c, h, w])
        })
    }

    /// The losses of B episodes of S steps (moved by `motion` [B,S,3], checked) whose C4 maps
    /// [B·S,C4,h,w] `c4` gives (computed inside the run's precision).
    fn losses_on(
        &self,
        motion: &Tensor,
        b0: &Tensor,
        targets: &Targets,
        train: bool,
        c4: impl FnOnce() -> Tensor,
    ) -> Result<TrainOutput> {
        let (b, steps) = (motion.size()[0], motion.size()[1]);
        let first = self.cfg.loss.first_step as i64;
        let dev = self.device;
        let b0 = b0.to_device(dev).to_kind(Kind::Float);
        let amodal = targets.amodal_box.to_device(dev).to_kind(Kind::Float);
        let class = targets.class.to_device(dev);
        let mask = targets.mask.to_device(dev).to_kind(Kind::Float);
        let used = steps - first;
        // The network in the run's precision; the losses in fp32 whatever it is.
        let (out, log_depth) = self.precision.run(dev, || -> Result<_> {
            let c4 = c4();
            let (input, log_depth) = self.gru_inputs(&c4, b, steps, motion, &b0)?;
            let cs = input.size();
            let fused = self.gru.seq(&input.view([b, steps, cs[1], cs[2], cs[3]]));
            let fused =
                fused
                    .narrow(1, first, used)
                    .reshape([b * used, self.gru.hidden, cs[2], cs[3]]);
            let rep = |t: &Tensor| t.repeat_interleave_self_int(used, 0, None::<i64>);
            Ok((
                self.heads(&fused, &rep(&b0), &rep(&amodal), train)?,
                log_depth,
            ))
        })??;
        let out = out.to_float();
        let deltas = self.coder.encode(&amodal, &b0);
        let mut losses = loss::temporal_loss(&out, &class, &deltas, &mask, used, &self.cfg.loss);
        let depth_loss = match (&self.aligned, log_depth) {
            (Some(a), Some(ld)) => {
                let l = depth::loss(&ld, &targets.depth.to_device(dev));
                losses.total = &losses.total + &l * a.depth_weight;
                Some(l.detach())
            }
            _ => None,
        };
        Ok(TrainOutput {
            losses,
            class_logits: out.class_logits.detach().view([b, used, CLASSES]),
            depth_loss,
        })
    }

    /// The conv-GRU's inputs [B·S,C,h,w] of B episodes of S steps from their C4 maps
    /// [B·S,C4,h,w]: the maps themselves (the paper's fusion), or each warped into its frame
    /// 0's coordinates ([`align::warp`]) at the depth head's (detached) estimate from frame 0,
    /// which comes back as log depth [B] for its loss.
    fn gru_inputs(
        &self,
        c4: &Tensor,
        b: i64,
        steps: i64,
        motion: &Tensor,
        b0: &Tensor,
    ) -> Result<(Tensor, Option<Tensor>)> {
        let Some(a) = &self.aligned else {
            return Ok((c4.shallow_clone(), None));
        };
        let cs = c4.size();
        let first = c4.view([b, steps, cs[1], cs[2], cs[3]]).select(1, 0);
        let log_depth = self.log_depth(a, &first, b0)?;
        let d = log_depth
            .detach()
            .to_kind(Kind::Float)
            .exp()
            .repeat_interleave_self_int(steps, 0, None::<i64>);
        let m = motion
            .to_device(self.device)
            .reshape([b * steps, MOTION_DIMS]);
        Ok((
            align::warp(c4, &m, &d, &a.k, C4_STRIDE, a.up),
            Some(log_depth),
        ))
    }

    /// The depth head's log depth [B] of the targets in `b0` [B,4] from frame 0's C4 maps.
    fn log_depth(&self, a: &Aligned, c4_first: &Tensor, b0: &Tensor) -> Result<Tensor> {
        let rois = a.c4_roi.apply(c4_first, b0, None)?;
        let (w, h) = (self.cfg.input.width, self.cfg.input.height);
        let geometry = depth::geometry(b0, &a.k, w, h, a.camera_height_m);
        Ok(a.head.log_depth(&rois, &geometry.to_device(self.device)))
    }

    /// Checks that `motion` is [lead…, 3] float.
    fn check_motion(motion: &Tensor, lead: &[i64]) -> Result<()> {
        let mut want = lead.to_vec();
        want.push(MOTION_DIMS);
        if motion.size() != want || !motion.is_floating_point() {
            return shape_err("motion", motion, &format!("{want:?} float"));
        }
        Ok(())
    }

    /// Whether the model fuses aligned views (`fusion.kind = "aligned"`).
    pub fn is_aligned(&self) -> bool {
        self.aligned.is_some()
    }

    /// Checks that a dataset's camera is the one the model's fusion assumes
    /// ([`ModelConfig::check_camera`]).
    pub fn check_camera(&self, camera: &evr_core::camera::CameraConfig) -> Result<()> {
        self.cfg.check_camera(camera)
    }

    /// The shapes and classes of a batch's boxes and targets for `b` episodes of `steps` frames.
    fn check_targets(&self, b: i64, steps: i64, b0: &Tensor, targets: &Targets) -> Result<()> {
        let first = self.cfg.loss.first_step as i64;
        if steps <= first {
            return Err(Error::Shape(format!(
                "{steps} frames, but loss.first_step is {first}"
            )));
        }
        Self::check_boxes("b0", b0, b)?;
        Self::check_boxes("targets.amodal_box", &targets.amodal_box, b)?;
        let m = self.cfg.mask.size;
        if targets.class.size() != [b] || targets.class.is_floating_point() {
            return shape_err("targets.class", &targets.class, &format!("[{b}] integer"));
        }
        if targets.mask.size() != [b, m, m] {
            return shape_err("targets.mask", &targets.mask, &format!("[{b},{m},{m}]"));
        }
        if targets.depth.size() != [b] || !targets.depth.is_floating_point() {
            return shape_err("targets.depth", &targets.depth, &format!("[{b}] float"));
        }
        let in_range = targets.class.ge(0).logical_and(&targets.class.lt(CLASSES));
        if in_range.all().int64_value(&[]) == 0 {
            return Err(Error::Shape(format!("targets.class outside 0..{CLASSES}")));
        }
        Ok(())
    }

    /// The state before the first frame of `batch` episodes.
    pub fn init_state(&self, batch: i64) -> State {
        let (h, w) = self.cfg.c4_size();
        let up = self.aligned.as_ref().map_or(1, |a| a.up);
        let (h, w) = (h * up, w * up);
        State {
            hidden: self.gru.zero_state(batch, h, w, self.device),
            steps: 0,
            depth: None,
        }
    }

    /// Feeds one frame [B,3,H,W] (RGB in [0,1]) whose camera moved by `motion` [B,3] since
    /// frame 0 ([`align::relative_motion`]; the paper's fusion ignores it) and predicts frame
    /// 0's target from b_0 [B,4]. Inference mode (running statistics); wrap in `tch::no_grad`
    /// unless gradients are wanted. The mask is pooled from the predicted amodal box
    /// (detached) of the predicted class.
    pub fn step(
        &self,
        state: &State,
        frame: &Tensor,
        motion: &Tensor,
        b0: &Tensor,
    ) -> Result<(State, Prediction)> {
        self.check_frames("frame", frame, 1)?;
        let b = frame.size()[0];
        Self::check_boxes("b0", b0, b)?;
        Self::check_motion(motion, &[b])?;
        if state.hidden.size()[0] != b {
            return shape_err("state", &state.hidden, &format!("batch {b}"));
        }
        self.step_on(state, Some(motion), b0, || self.features(frame))
    }

    /// One step from the C4 map that `c4` gives (computed inside this step's precision), its
    /// outputs in fp32. No `motion` is frame 0's pose (the identity, without a warp).
    fn step_on(
        &self,
        state: &State,
        motion: Option<&Tensor>,
        b0: &Tensor,
        c4: impl FnOnce() -> Tensor,
    ) -> Result<(State, Prediction)> {
        let (state, p) = self
            .precision
            .run(self.device, || self.step_here(state, &c4(), motion, b0))??;
        Ok(Self::to_fp32(state, p))
    }

    /// The C4 map of a batch of frames [B,3,H,W] (the backbone), in this thread's precision.
    fn features(&self, frame: &Tensor) -> Tensor {
        self.backbone
            .forward(&backbone::normalize(&frame.to_device(self.device)), false)
    }

    /// What callers keep is fp32 (the fused map too: the next step starts from it).
    fn to_fp32(state: State, p: Prediction) -> (State, Prediction) {
        (
            State {
                hidden: state.hidden.to_kind(Kind::Float),
                steps: state.steps,
                depth: state.depth.map(|d| d.to_kind(Kind::Float)),
            },
            Prediction {
                class_probs: p.class_probs.to_kind(Kind::Float),
                amodal_box: p.amodal_box.to_kind(Kind::Float),
                mask_probs: p.mask_probs.to_kind(Kind::Float),
                depth: p.depth.map(|d| d.to_kind(Kind::Float)),
            },
        )
    }

    /// The GRU input of one step and the depth the state keeps: the C4 map itself (the
    /// paper's fusion), or warped into frame 0 at the state's depth — estimated from this
    /// frame when it is frame 0 and no depth was given.
    fn step_input(
        &self,
        state: &State,
        c4: &Tensor,
        motion: Option<&Tensor>,
        b0: &Tensor,
    ) -> Result<(Tensor, Option<Tensor>)> {
        let Some(a) = &self.aligned else {
            return Ok((c4.shallow_clone(), None));
        };
        let depth = match &state.depth {
            Some(d) => Some(d.to_device(self.device).to_kind(Kind::Float)),
            None if state.steps == 0 => Some(self.log_depth(a, c4, b0)?.to_kind(Kind::Float).exp()),
            None => None,
        };
        let input = match (motion, &depth) {
            (None, _) => align::unwarped(c4, &a.k, C4_STRIDE, a.up),
            (Some(m), Some(d)) => {
                align::warp(c4, &m.to_device(self.device), d, &a.k, C4_STRIDE, a.up)
            }
            (Some(_), None) => {
                return Err(Error::Shape(
                    "a moved frame after a first one without motion: no depth to warp at".into(),
                ));
            }
        };
        Ok((input, depth))
    }

    /// [`TemporalMaskRcnn::step`] from the frame's C4 map, in whatever precision this thread is
    /// in.
    fn step_here(
        &self,
        state: &State,
        c4: &Tensor,
        motion: Option<&Tensor>,
        b0: &Tensor,
    ) -> Result<(State, Prediction)> {
        let b0 = b0.to_device(self.device).to_kind(Kind::Float);
        let (input, depth) = self.step_input(state, c4, motion, &b0)?;
        let hidden = self.gru.step(&input, &state.hidden);
        let rois = self.roi.apply(&hidden, &b0, None)?;
        let (logits, deltas) = self.head.box_outputs(&self.head.res5(&rois, false));
        let class_probs = logits.softmax(-1, Kind::Float);
        let class = class_probs.argmax(-1, false);
        let amodal_box = self.coder.decode(&select_class(&deltas, &class), &b0);
        let mrois = self.roi.apply(&hidden, &amodal_box.detach(), None)?;
        let mask = self.head.mask_logits(&self.head.res5(&mrois, false));
        let mask_probs = select_class(&mask, &class).sigmoid();
        Ok((
            State {
                hidden,
                steps: state.steps + 1,
                depth: depth.as_ref().map(Tensor::shallow_clone),
            },
            Prediction {
                class_probs,
                amodal_box,
                mask_probs,
                depth,
            },
        ))
    }

    /// [`TemporalMaskRcnn::step`] over frames [B,S,3,H,W] moved by `motion` [B,S,3]: one
    /// prediction per step. `depth` [B] replaces the aligned fusion's estimate of the target's
    /// depth (the oracle bound); the paper's fusion ignores both.
    pub fn predict_sequence(
        &self,
        frames: &Tensor,
        motion: &Tensor,
        b0: &Tensor,
        depth: Option<&Tensor>,
    ) -> Result<Vec<Prediction>> {
        self.check_frames("frames", frames, 2)?;
        let s = frames.size();
        Self::check_motion(motion, &[s[0], s[1]])?;
        let mut state = self.init_state(s[0]);
        if let Some(d) = depth {
            if d.size() != [s[0]] {
                return shape_err("depth", d, &format!("[{}] float", s[0]));
            }
            state.depth = Some(d.to_device(self.device).to_kind(Kind::Float));
        }
        let mut out = Vec::with_capacity(s[1] as usize);
        for t in 0..s[1] {
            let (next, p) = self.step(&state, &frames.select(1, t), &motion.select(1, t), b0)?;
            state = next;
            out.push(p);
        }
        Ok(out)
    }

    /// [`TemporalMaskRcnn::predict_sequence`] on one frame [B,3,H,W] shown `steps` times (the
    /// PP* view): the backbone, most of a step's cost, runs once and its C4 map feeds every
    /// step's ConvGRU and heads, so the predictions are those of the repeated frames (for the
    /// aligned fusion: of frames that did not move, whose warp is the identity).
    pub fn predict_repeated(
        &self,
        frame: &Tensor,
        steps: i64,
        b0: &Tensor,
    ) -> Result<Vec<Prediction>> {
        self.check_frames("frame", frame, 1)?;
        let b = frame.size()[0];
        Self::check_boxes("b0", b0, b)?;
        let mut state = self.init_state(b);
        let mut out = Vec::with_capacity(steps.max(0) as usize);
        let c4 = self.precision.run(self.device, || self.features(frame))?;
        for _ in 0..steps {
            let (next, p) = self.step_on(&state, None, b0, || c4.shallow_clone())?;
            state = next;
            out.push(p);
        }
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tch::nn::OptimizerConfig;

    fn fixture() -> ModelConfig {
        config::fixture()
    }

    /// No motion for frames [B,S,…].
    fn still_of(frames: &Tensor) -> Tensor {
        let s = frames.size();
        still(s[0], s[1])
    }

    /// Frames [N,S,3,H,W], b0 [N,4], targets: an ellipse of a class colour whose amodal box may
    /// leave the image, half hidden behind a grey bar; the view pans by a few pixels per step.
    fn synthetic(cfg: &ModelConfig, classes: &[i64], steps: i64) -> (Tensor, Tensor, Targets) {
        let (h, w) = (cfg.input.height as usize, cfg.input.width as usize);
        let canvas = Canvas {
            width: w as u32,
            height: h as u32,
            border: 24,
        };
        let palette: [[f32; 3]; 8] = [
            [0.9, 0.1, 0.1],
            [0.1, 0.9, 0.1],
            [0.1, 0.1, 0.9],
            [0.9, 0.9, 0.1],
            [0.9, 0.1, 0.9],
            [0.1, 0.9, 0.9],
            [1.0, 0.6, 0.2],
            [0.4, 0.2, 0.7],
        ];
        let boxes: [[f32; 4]; 4] = [
            [10.0, 20.0, 60.0, 70.0],
            [-15.0, 40.0, 40.0, 100.0],
            [70.0, -10.0, 130.0, 50.0],
            [40.0, 30.0, 90.0, 80.0],
        ];
        let n = classes.len();
        let mut frames = vec![0f32; n * steps as usize * 3 * h * w];
        let (mut b0s, mut amodals, mut masks) = (Vec::new(), Vec::new(), Vec::new());
        for (i, &c) in classes.iter().enumerate() {
            let a = boxes[i % boxes.len()];
            let (cx, cy) = ((a[0] + a[2]) / 2.0, (a[1] + a[3]) / 2.0);
            let (rx, ry) = ((a[2] - a[0]) / 2.0, (a[3] - a[1]) / 2.0);
            // The occluder hides the right third of the object in frame 0.
            let occ_x = a[2] - (a[2] - a[0]) / 3.0;
            for t in 0..steps as usize {
                let pan = 3.0 * t as f32;
                for y in 0..h {
                    for x in 0..w {
                        let (px, py) = (x as f32 + 0.5 + pan, y as f32 + 0.5);
                        let (dx, dy) = ((px - cx) / rx, (py - cy) / ry);
                        let grey = 0.5 + 0.05 * (((x * 7 + y * 13 + i * 5) % 11) as f32 / 11.0);
                        let mut rgb = [grey; 3];
                        if dx * dx + dy * dy <= 1.0 {
                            rgb = palette[c as usize];
                        }
                        if px >= occ_x && px < occ_x + 12.0 {
                            rgb = [0.3; 3];
                        }
                        for (ch, v) in rgb.iter().enumerate() {
                            let idx = (((i * steps as usize + t) * 3 + ch) * h + y) * w + x;
                            frames[idx] = *v;
                        }
                    }
                }
            }
            let vis = [
                a[0].max(0.0),
                a[1].max(0.0),
                occ_x.min(w as f32),
                a[3].min(h as f32),
            ];
            b0s.extend_from_slice(&vis);
            amodals.extend_from_slice(&a);
            let m = masks::tests_support::ellipse(&canvas, a);
            let bt = Tensor::from_slice(&a).view([1, 4]);
            masks.push(masks::crop_mask_targets(&m, &bt, &canvas, cfg.mask.size).unwrap());
        }
        let frames = Tensor::from_slice(&frames).view([n as i64, steps, 3, h as i64, w as i64]);
        let b0 = Tensor::from_slice(&b0s).view([n as i64, 4]);
        let targets = Targets {
            class: Tensor::from_slice(classes),
            amodal_box: Tensor::from_slice(&amodals).view([n as i64, 4]),
            mask: Tensor::cat(&masks, 0),
            depth: Tensor::full([n as i64], 2.0, (Kind::Float, Device::Cpu)),
        };
        (frames, b0, targets)
    }

    #[test]
    fn shapes_errors_and_incremental_equals_batch() {
        tch::manual_seed(0);
        let cfg = fixture();
        let vs = nn::VarStore::new(Device::Cpu);
        let model = TemporalMaskRcnn::new(&vs, &cfg).unwrap();
        let (frames, b0, targets) = synthetic(&cfg, &[1, 4], 3);
        let out = model
            .forward_train(&frames, &still_of(&frames), &b0, &targets, true)
            .unwrap();
        assert_eq!(out.class_logits.size(), vec![2, 3, CLASSES]);
        assert_eq!(out.losses.per_step.size(), vec![3]);
        assert!(out.losses.total.double_value(&[]).is_finite());

        // Eval-mode forward over the sequence equals feeding the frames one by one.
        let _g = tch::no_grad_guard();
        let eval = model
            .forward_train(&frames, &still_of(&frames), &b0, &targets, false)
            .unwrap();
        let preds = model
            .predict_sequence(&frames, &still_of(&frames), &b0, None)
            .unwrap();
        assert_eq!(preds.len(), 3);
        for (t, p) in preds.iter().enumerate() {
            let want = eval
                .class_logits
                .select(1, t as i64)
                .softmax(-1, Kind::Float);
            assert!(p.class_probs.allclose(&want, 1e-5, 1e-5, false), "step {t}");
            assert_eq!(p.amodal_box.size(), vec![2, 4]);
            assert_eq!(p.mask_probs.size(), vec![2, cfg.mask.size, cfg.mask.size]);
        }
        // The PP* view: one frame shown three times, its backbone run once.
        let first = frames.select(1, 0);
        let repeated = first.unsqueeze(1).repeat([1, 3, 1, 1, 1]);
        let want = model
            .predict_sequence(&repeated, &still_of(&repeated), &b0, None)
            .unwrap();
        let got = model.predict_repeated(&first, 3, &b0).unwrap();
        assert_eq!(got.len(), 3);
        for (t, (g, w)) in got.iter().zip(&want).enumerate() {
            for (a, b) in [
                (&g.class_probs, &w.class_probs),
                (&g.amodal_box, &w.amodal_box),
                (&g.mask_probs, &w.mask_probs),
            ] {
                assert!(a.allclose(b, 1e-6, 1e-6, false), "repeated step {t}");
            }
        }
        // And the steps do differ: the GRU state moves on even though the frame does not.
        assert!(
            !got[0]
                .class_probs
                .allclose(&got[2].class_probs, 1e-7, 1e-7, false)
        );
        assert_eq!(
            model.init_state(2).hidden.size(),
            vec![2, cfg.gru.hidden, 6, 8]
        );

        // Wrong shapes are errors naming the argument, not panics.
        let e = model
            .forward_train(
                &frames.narrow(3, 0, 50),
                &still_of(&frames),
                &b0,
                &targets,
                true,
            )
            .unwrap_err()
            .to_string();
        assert!(e.contains("frames"), "{e}");
        let e = model.step(
            &model.init_state(2),
            &frames.select(1, 0),
            &still(2, 1).select(1, 0),
            &b0.narrow(0, 0, 1),
        );
        assert!(e.unwrap_err().to_string().contains("b0"));
        let bad = Targets {
            class: Tensor::from_slice(&[1i64, 8]),
            amodal_box: targets.amodal_box.shallow_clone(),
            mask: targets.mask.shallow_clone(),
            depth: targets.depth.shallow_clone(),
        };
        assert!(
            model
                .forward_train(&frames, &still_of(&frames), &b0, &bad, true)
                .is_err()
        );
    }

    /// A motion [B,S,3] that strafes right 0.1 m and turns left 3° per step.
    fn moving(b: i64, steps: i64) -> Tensor {
        let per: Vec<f32> = (0..b * steps)
            .flat_map(|i| {
                let t = (i % steps) as f32;
                [0.1 * t, 0.05 * t, (3.0 * t).to_radians()]
            })
            .collect();
        Tensor::from_slice(&per).view([b, steps, MOTION_DIMS])
    }

    #[test]
    fn aligned_fusion_without_motion_is_the_replicated_first_frame() {
        for up in [1, 2] {
            aligned_without_motion(up);
        }
    }

    fn aligned_without_motion(up: u32) {
        tch::manual_seed(5);
        let mut cfg = config::fixture_aligned();
        if let FusionConfig::Aligned { upsample, .. } = &mut cfg.fusion {
            *upsample = up;
        }
        let vs = nn::VarStore::new(Device::Cpu);
        let model = TemporalMaskRcnn::new(&vs, &cfg).unwrap();
        assert!(model.is_aligned());
        assert_eq!(
            vs.variables()["gru.gates.weight"].size()[1],
            cfg.c4_channels() + 1 + cfg.gru.hidden,
            "the GRU reads C4 and the validity channel"
        );
        let (frames, b0, _) = synthetic(&cfg, &[1, 4], 3);
        let first = frames.select(1, 0);
        let repeated = first.unsqueeze(1).repeat([1, 3, 1, 1, 1]);
        let _g = tch::no_grad_guard();
        // All frames at the start pose: the warp is the identity, whatever the depth.
        let (h, w) = cfg.c4_size();
        let up = i64::from(up);
        assert_eq!(model.init_state(2).hidden.size()[2..], [h * up, w * up]);
        let warped = model
            .predict_sequence(&repeated, &still_of(&repeated), &b0, None)
            .unwrap();
        let unwarped = model.predict_repeated(&first, 3, &b0).unwrap();
        for (t, (a, b)) in warped.iter().zip(&unwarped).enumerate() {
            for (x, y) in [
                (&a.class_probs, &b.class_probs),
                (&a.amodal_box, &b.amodal_box),
                (&a.mask_probs, &b.mask_probs),
            ] {
                assert!(x.allclose(y, 1e-5, 1e-5, false), "step {t}");
            }
        }
    }

    #[test]
    fn aligned_fusion_trains_its_depth_head_and_steps_as_it_trains() {
        tch::manual_seed(6);
        let cfg = config::fixture_aligned();
        let vs = nn::VarStore::new(Device::Cpu);
        let model = TemporalMaskRcnn::new(&vs, &cfg).unwrap();
        let (frames, b0, targets) = synthetic(&cfg, &[2, 7], 3);
        let motion = moving(2, 3);
        let out = model
            .forward_train(&frames, &motion, &b0, &targets, true)
            .unwrap();
        let depth = out
            .depth_loss
            .as_ref()
            .expect("a depth loss")
            .double_value(&[]);
        assert!(depth.is_finite() && depth >= 0.0);
        out.losses.total.backward();
        for name in ["depth.fc1.weight", "depth.fc2.bias", "gru.gates.weight"] {
            let g = vs.variables()[name].grad();
            assert!(g.abs().sum(Kind::Float).double_value(&[]) > 0.0, "{name}");
        }
        // Inference steps see what training saw: the eval-mode losses' logits are the
        // incremental predictions', motion and estimated depth included.
        let _g = tch::no_grad_guard();
        let eval = model
            .forward_train(&frames, &motion, &b0, &targets, false)
            .unwrap();
        let preds = model.predict_sequence(&frames, &motion, &b0, None).unwrap();
        for (t, p) in preds.iter().enumerate() {
            let want = eval
                .class_logits
                .select(1, t as i64)
                .softmax(-1, Kind::Float);
            assert!(p.class_probs.allclose(&want, 1e-5, 1e-5, false), "step {t}");
        }
        // The warp matters once the camera moved: the same frames without motion differ after
        // step 0, and so does another depth (the oracle's), which step 0 cannot see.
        let still = model
            .predict_sequence(&frames, &still_of(&frames), &b0, None)
            .unwrap();
        let far = Tensor::full([2], 6.0, (Kind::Float, Device::Cpu));
        let oracle = model
            .predict_sequence(&frames, &motion, &b0, Some(&far))
            .unwrap();
        assert!(
            preds[0]
                .class_probs
                .allclose(&still[0].class_probs, 1e-6, 1e-6, false)
        );
        assert!(
            preds[0]
                .class_probs
                .allclose(&oracle[0].class_probs, 1e-6, 1e-6, false)
        );
        for other in [&still, &oracle] {
            assert!(
                !preds[2]
                    .mask_probs
                    .allclose(&other[2].mask_probs, 1e-5, 1e-5, false)
            );
        }
        // Every step reports the depth it warped at: the estimate, or the oracle's.
        let est = preds[0].depth.as_ref().expect("the aligned fusion's depth");
        assert_eq!(est.size(), vec![2]);
        assert!(preds[2].depth.as_ref().unwrap().equal(est));
        assert!(oracle[1].depth.as_ref().unwrap().equal(&far));
        assert!(still[0].depth.as_ref().unwrap().equal(est));
        // Wrong motion shapes are errors naming it.
        let e = model
            .forward_train(&frames, &moving(2, 2), &b0, &targets, true)
            .unwrap_err();
        assert!(e.to_string().contains("motion"), "{e}");
    }

    #[test]
    fn bf16_autocast_trains_and_predicts_in_fp32_tensors_close_to_fp32() {
        tch::manual_seed(0);
        let cfg = fixture();
        let vs = nn::VarStore::new(Device::Cpu);
        let mut model = TemporalMaskRcnn::new(&vs, &cfg).unwrap();
        let (frames, b0, targets) = synthetic(&cfg, &[1, 4], 3);
        // Inference-mode losses, so both passes see the same (running) statistics.
        let fp32 = model
            .forward_train(&frames, &still_of(&frames), &b0, &targets, false)
            .unwrap();
        model.set_precision(Precision::Bf16);
        let bf16 = model
            .forward_train(&frames, &still_of(&frames), &b0, &targets, false)
            .unwrap();
        assert_eq!(bf16.losses.total.kind(), Kind::Float, "losses are fp32");
        let (a, b) = (
            fp32.losses.total.double_value(&[]),
            bf16.losses.total.double_value(&[]),
        );
        assert!(
            b.is_finite() && (a - b).abs() <= 0.03 * a.abs(),
            "{a} vs {b}"
        );
        // The backward pass reaches the fp32 weights with fp32 gradients.
        bf16.losses.total.backward();
        let w = &vs.variables()["backbone.conv1.weight"];
        assert_eq!(w.grad().kind(), Kind::Float);
        assert!(w.grad().abs().sum(Kind::Float).double_value(&[]) > 0.0);
        // Incremental steps hand back fp32 predictions and state.
        let _g = tch::no_grad_guard();
        let (state, p) = model
            .step(
                &model.init_state(2),
                &frames.select(1, 0),
                &still(2, 1).select(1, 0),
                &b0,
            )
            .unwrap();
        assert_eq!(state.hidden.kind(), Kind::Float);
        assert_eq!(p.class_probs.kind(), Kind::Float);
        assert_eq!(p.mask_probs.kind(), Kind::Float);
        let want = fp32.class_logits.select(1, 0).softmax(-1, Kind::Float);
        assert!(p.class_probs.allclose(&want, 0.05, 0.02, false));
        assert!(!crate::precision::autocast_enabled(Device::Cpu));
    }

    #[test]
    fn paper_model_has_torchvision_resnet50_shapes() {
        let mut cfg = ModelConfig::load(
            Path::new(env!("CARGO_MANIFEST_DIR")).join("../manifests/models/paper.json"),
        )
        .unwrap();
        // Full widths, small frames: the wiring of the paper model without its CPU cost.
        cfg.input.height = 64;
        cfg.input.width = 80;
        let vs = nn::VarStore::new(Device::Cpu);
        let model = TemporalMaskRcnn::new(&vs, &cfg).unwrap();
        let v = vs.variables();
        // torchvision resnet50's state dict less fc (2) and num_batches_tracked (53).
        let trunk = v
            .keys()
            .filter(|k| k.starts_with("backbone.") || k.starts_with("head.layer4."))
            .count();
        assert_eq!(trunk, 265);
        for (name, shape) in [
            ("backbone.conv1.weight", vec![64, 3, 7, 7]),
            ("backbone.layer1.0.downsample.0.weight", vec![256, 64, 1, 1]),
            ("backbone.layer2.0.conv2.weight", vec![128, 128, 3, 3]),
            ("backbone.layer3.5.conv3.weight", vec![1024, 256, 1, 1]),
            ("head.layer4.0.conv1.weight", vec![512, 1024, 1, 1]),
            ("head.layer4.0.downsample.1.running_var", vec![2048]),
            ("head.layer4.2.conv3.weight", vec![2048, 512, 1, 1]),
            ("head.bbox_pred.weight", vec![32, 2048]),
            ("head.conv5_mask.weight", vec![2048, 256, 2, 2]),
        ] {
            assert_eq!(v[name].size(), shape, "{name}");
        }
        let (frames, b0, targets) = synthetic(&cfg, &[3], 2);
        let out = model
            .forward_train(&frames, &still_of(&frames), &b0, &targets, true)
            .unwrap();
        assert!(out.losses.total.double_value(&[]).is_finite());
    }

    #[test]
    fn a_saved_model_loads_into_a_fresh_one() {
        let cfg = fixture();
        let (frames, b0, _) = synthetic(&cfg, &[2, 6], 2);
        tch::manual_seed(11);
        let vs = nn::VarStore::new(Device::Cpu);
        let a = TemporalMaskRcnn::new(&vs, &cfg).unwrap();
        let dir = std::env::temp_dir().join(format!("evr-model-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("model.safetensors");
        vs.save(&path).unwrap();
        tch::manual_seed(12);
        let mut vs2 = nn::VarStore::new(Device::Cpu);
        let b = TemporalMaskRcnn::new(&vs2, &cfg).unwrap();
        vs2.load(&path).unwrap();
        let _g = tch::no_grad_guard();
        let pa = a
            .predict_sequence(&frames, &still_of(&frames), &b0, None)
            .unwrap();
        let pb = b
            .predict_sequence(&frames, &still_of(&frames), &b0, None)
            .unwrap();
        assert!(pa[1].class_probs.equal(&pb[1].class_probs));
        assert!(pa[1].mask_probs.equal(&pb[1].mask_probs));
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn freeze_at_stops_gradients_of_the_stem_and_res2() {
        let mut cfg = fixture();
        cfg.backbone.freeze_at = 2;
        let vs = nn::VarStore::new(Device::Cpu);
        let _m = TemporalMaskRcnn::new(&vs, &cfg).unwrap();
        for (name, t) in vs.variables() {
            let frozen = name.starts_with("backbone.conv1.")
                || name.starts_with("backbone.bn1.")
                || name.starts_with("backbone.layer1.");
            if frozen {
                assert!(!t.requires_grad(), "{name}");
            } else if name.starts_with("backbone.layer2.") && name.ends_with("weight") {
                assert!(t.requires_grad(), "{name}");
            }
        }
    }

    #[test]
    fn a_tiny_model_overfits_a_handful_of_sequences() {
        tch::manual_seed(7);
        let cfg = fixture();
        let vs = nn::VarStore::new(Device::Cpu);
        let model = TemporalMaskRcnn::new(&vs, &cfg).unwrap();
        let classes = [0i64, 2, 5, 7];
        let (frames, b0, targets) = synthetic(&cfg, &classes, 3);
        let mut opt = nn::Sgd {
            momentum: 0.9,
            ..Default::default()
        }
        .build(&vs, cfg.training.stage1.lr)
        .unwrap();
        let start = std::time::Instant::now();
        let mut losses = Vec::new();
        // 100 steps reach ~300× (0.13 s a step on one idle core); the test asks for 10×.
        for _ in 0..100 {
            let out = model
                .forward_train(&frames, &still_of(&frames), &b0, &targets, true)
                .unwrap();
            opt.backward_step(&out.losses.total);
            losses.push(out.losses.total.double_value(&[]));
        }
        let first = losses[0];
        let last = losses[losses.len() - 10..].iter().sum::<f64>() / 10.0;
        eprintln!(
            "overfit: loss {first:.3} -> {last:.4} in {:.1} s",
            start.elapsed().as_secs_f64()
        );
        assert!(first / last >= 10.0, "loss {first} -> {last}");

        let _g = tch::no_grad_guard();
        let preds = model
            .predict_sequence(&frames, &still_of(&frames), &b0, None)
            .unwrap();
        let last = preds.last().unwrap();
        let got: Vec<i64> = Vec::try_from(last.class_probs.argmax(-1, false)).unwrap();
        assert_eq!(got, classes.to_vec());
        // The amodal box is close to the GT (IoU), including the ones beyond the image.
        let p = &last.amodal_box;
        let g = &targets.amodal_box;
        let lo = p.maximum(g);
        let hi = p.minimum(g);
        let inter = (hi.select(1, 2) - lo.select(1, 0)).clamp_min(0.0)
            * (hi.select(1, 3) - lo.select(1, 1)).clamp_min(0.0);
        let area =
            |b: &Tensor| (b.select(1, 2) - b.select(1, 0)) * (b.select(1, 3) - b.select(1, 1));
        let iou = &inter / (area(p) + area(g) - &inter);
        assert!(iou.min().double_value(&[]) > 0.7, "{iou:?}");
    }
}
