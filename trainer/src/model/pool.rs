//! Max-pooling on the CPU through libtorch's channels-last kernel. libtorch pools a contiguous
//! [N,C,H,W] map with a scalar loop and a channels-last one with vectorised code: for the
//! policy's small maps the copy into channels-last and back plus the vectorised pool take about
//! half the time (its four 2×2 pools at 32 observations of 96×120: 14 against 30 ms). A
//! maximum is exact and both kernels keep the first maximum of a window for the backward pass,
//! so the values and the gradients are the same bits either way (tested below); only the time
//! changes. (The backbone's stem pool already gets channels-last maps from the loader's
//! permuted frames, and at the paper's 64 channels the detour gains nothing, so it pools
//! directly.) At inference both apply their ReLU to the pooled map ([`relu_pooled`]), exactly.
use tch::{Device, Tensor};

/// `max_pool2d` of an [N,C,H,W] map (kernel, stride, padding, no dilation, floor) in the
/// memory format libtorch would give: a contiguous map on the CPU goes through channels-last
/// and comes back contiguous, anything else is pooled directly.
pub fn max_pool2d(x: &Tensor, kernel: i64, stride: i64, padding: i64) -> Tensor {
    let pool = |x: &Tensor| {
        x.max_pool2d(
            [kernel, kernel],
            [stride, stride],
            [padding, padding],
            [1, 1],
            false,
        )
    };
    // A channels-last input already takes the fast kernel, and its output must stay
    // channels-last: the layers after it round differently on another layout.
    if x.device() != Device::Cpu || x.dim() != 4 || !x.is_contiguous() {
        return pool(x);
    }
    pool(&x.permute([0, 2, 3, 1]).contiguous().permute([0, 3, 1, 2])).contiguous()
}

/// `pool(relu(x))` for a max-pool `pool`, computed as `relu(pool(x))` when no gradient flows
/// through `x` (inference: the environment, rollouts, predictions), with the ReLU on a quarter
/// of the values. ReLU is monotonic, so a window's maximum commutes with it: the same bits.
/// With gradients it keeps the order as written: the gradients would be the same values, but
/// they would reach the layer before in another memory layout, and BatchNorm's backward sums
/// them in another order (the stage-2 replay differed in the 9th digit of the gradient norm).
pub fn relu_pooled(x: &Tensor, pool: impl Fn(&Tensor) -> Tensor) -> Tensor {
    if x.requires_grad() {
        pool(&x.relu())
    } else {
        pool(x).relu()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tch::Kind;

    #[test]
    fn pooling_through_channels_last_changes_no_bit_of_values_or_gradients() {
        tch::manual_seed(1);
        // Flat regions make ties (rendered walls do), which both kernels must break alike.
        let flat = Tensor::rand([2, 3, 9, 11], (Kind::Float, Device::Cpu)).round();
        let noisy = Tensor::randn([2, 3, 9, 11], (Kind::Float, Device::Cpu));
        for x in [flat, noisy] {
            for (k, s, p) in [(2, 2, 0), (3, 2, 1)] {
                let a = x.copy().set_requires_grad(true);
                let b = x.copy().set_requires_grad(true);
                let pa = a.max_pool2d([k, k], [s, s], [p, p], [1, 1], false);
                let pb = max_pool2d(&b, k, s, p);
                assert!(pb.is_contiguous());
                assert!(pa.equal(&pb), "values, kernel {k}");
                let w = Tensor::randn(pa.size(), (Kind::Float, Device::Cpu));
                (&pa * &w).sum(Kind::Float).backward();
                (&pb * &w).sum(Kind::Float).backward();
                assert!(a.grad().equal(&b.grad()), "gradients, kernel {k}");
                // A channels-last map (the backbone's, from the loader's permuted frames)
                // keeps its layout.
                let cl = x.permute([0, 2, 3, 1]).contiguous().permute([0, 3, 1, 2]);
                let (pc, pd) = (
                    cl.max_pool2d([k, k], [s, s], [p, p], [1, 1], false),
                    max_pool2d(&cl, k, s, p),
                );
                assert!(pc.equal(&pd) && pc.stride() == pd.stride());
            }
        }
    }

    #[test]
    fn relu_after_pooling_changes_no_bit() {
        tch::manual_seed(2);
        // Whole-number values from −2 to 2: ties, exact zeros and all-negative windows.
        let ties = (Tensor::rand([2, 4, 10, 12], (Kind::Float, Device::Cpu)) * 5.0 - 2.5).round();
        let noisy = Tensor::randn([2, 4, 10, 12], (Kind::Float, Device::Cpu));
        let cl = noisy
            .permute([0, 2, 3, 1])
            .contiguous()
            .permute([0, 3, 1, 2]);
        for x in [ties, noisy, cl] {
            for (k, s, p) in [(2, 2, 0), (3, 2, 1)] {
                let pool = |t: &Tensor| max_pool2d(t, k, s, p);
                let want = pool(&x.relu());
                let got = tch::no_grad(|| relu_pooled(&x, pool));
                assert!(want.equal(&got), "kernel {k}");
                assert_eq!(want.stride(), got.stride());
                // With gradients, as written.
                let a = x.copy().set_requires_grad(true);
                let b = x.copy().set_requires_grad(true);
                let (pa, pb) = (pool(&a.relu()), relu_pooled(&b, pool));
                assert!(pa.equal(&pb));
                (&pa * 2.0).sum(Kind::Float).backward();
                (&pb * 2.0).sum(Kind::Float).backward();
                assert!(a.grad().equal(&b.grad()) && a.grad().stride() == b.grad().stride());
            }
        }
    }
}
