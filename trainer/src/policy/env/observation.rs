//! The policy's input: the box-mask image I^b and the observation [I^b, I_0, I_t].
use crate::model::config::InputConfig;
use evr_core::canvas::Canvas;
use evr_core::shards::InstanceRecord;
use tch::Tensor;

/// The policy's view: [I^b, I_0, I_t], with I_t the current frame at the policy's size; at a
/// reset the current frame is I_0 itself.
pub(super) fn observation(bmask: &Tensor, first: &Tensor, current: &Tensor, reset: bool) -> Tensor {
    let first = if reset { current } else { first };
    Tensor::cat(&[bmask, first, current], 1)
}

/// I^b: b_0 drawn as a filled box at the policy's input size, [N,1,h,w].
pub(super) fn box_masks(
    instances: &[InstanceRecord],
    input: &InputConfig,
    canvas: &Canvas,
) -> Tensor {
    let (h, w) = (input.height, input.width);
    let (sx, sy) = (
        w as f32 / canvas.width as f32,
        h as f32 / canvas.height as f32,
    );
    let mut data = vec![0f32; instances.len() * (h * w) as usize];
    for (k, inst) in instances.iter().enumerate() {
        let b = inst.visible_box.scaled(sx, sy);
        let plane = &mut data[k * (h * w) as usize..(k + 1) * (h * w) as usize];
        for y in 0..h {
            let cy = y as f32 + 0.5;
            if cy < b.y0 || cy >= b.y1 {
                continue;
            }
            for x in 0..w {
                let cx = x as f32 + 0.5;
                if cx >= b.x0 && cx < b.x1 {
                    plane[(y * w + x) as usize] = 1.0;
                }
            }
        }
    }
    Tensor::from_slice(&data).view([instances.len() as i64, 1, h, w])
}
