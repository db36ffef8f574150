#!/usr/bin/env python3
"""Regenerate `tests/fixtures/torchvision/`: small ResNets built from torchvision's own code, with
their state dicts and reference outputs, for the Rust test `trainer/tests/torchvision.rs` that
checks our trunk (`backbone::ResNetC4`, `heads::Res5Head`'s `layer4`) against torchvision layer
for layer.

Regenerate (needs torch + torchvision, which the project venv does not have; any recent pair
works, the files were made with torch 2.13 / torchvision 0.28 on the CPU):

    python3 -m venv /tmp/tvenv
    /tmp/tvenv/bin/pip install torch torchvision safetensors numpy
    /tmp/tvenv/bin/python scripts/make_torchvision_fixture.py [--out tests/fixtures/torchvision]

What it does:
  * builds each net from `torchvision.models.resnet.BasicBlock` / `Bottleneck` and
    `torchvision.models.resnet.ResNet._make_layer` (called on a small module carrying the
    attributes it reads) with torchvision's stem (conv1 7×7/2 pad 3, bn1, ReLU, maxpool 3/2
    pad 1) and torchvision's weight init, at a small width and the block counts of our config
    (`ModelConfig::blocks`: depth 18 → [2,2,2,2] basic, depth 50 → [3,4,6,3] bottleneck);
  * asserts that the same builder at width 1 gives exactly the state-dict names and shapes of
    `torchvision.models.resnet18()` / `resnet50()`, so the small nets are torchvision's
    architecture, only narrower;
  * scales every convolution by a random factor and sets every BatchNorm's weight, bias,
    running_mean and running_var at random around the statistics its input really has (so the
    activations stay O(1) while the variances spread over ~1e-6…10, far from 1; the last BN
    of each residual branch has a smaller γ so the residual sum grows slowly and float32
    rounding stays ≤ ~3e-5, checked against torch's own float32 forward): an eps, a
    mean/var mix-up, a missing block ReLU or the stride on the wrong convolution changes the
    outputs far beyond the test's tolerance (the script checks eps = 0 and 1e-3, no ReLU in
    layer1.0 and maskrcnn-benchmark's STRIDE_IN_1X1);
  * computes, in eval mode and float64 from the float32 weights, C4 = layer3's output for a
    fixed random input [2,3,64,96] and res5 = layer4 applied to (the float32) C4;
  * writes `<net>.torchvision.safetensors` (the `state_dict()` as torchvision gives it, `fc.*`
    and `num_batches_tracked` included) and `<net>.io.safetensors` (`input`, `c4`, `res5`,
    float32), after checking that `scripts/torchvision_to_safetensors.py` converts the
    safetensors file and a `torch.save`d `.pth` of the same state dict to identical files.
Fixed seed: the files are the same on every run (on the same torch build).
"""
import argparse
import os
import shutil
import subprocess
import sys
import tempfile

import numpy as np
import torch
import torch.nn as nn
import torchvision
from safetensors.numpy import load_file
from safetensors.torch import save_file
from torchvision.models.resnet import BasicBlock, Bottleneck, ResNet

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
CONVERTER = os.path.join(HERE, "torchvision_to_safetensors.py")

# name → (torchvision constructor, block, blocks per stage = ModelConfig::blocks(), stem width).
# Stem 4 (backbone.width 1/16) for ResNet-18 and 2 (1/32) for ResNet-50, whose bottlenecks have
# 4× the channels: the whole folder stays near half a megabyte.
NETS = {
    "resnet18": (torchvision.models.resnet18, BasicBlock, [2, 2, 2, 2], 4),
    "resnet50": (torchvision.models.resnet50, Bottleneck, [3, 4, 6, 3], 2),
}
INPUT = (2, 3, 64, 96)  # C4 4×6, res5 2×3
SEED = 20240522
TOLERANCE = 1e-4  # the Rust test's max abs error


class SmallResNet(nn.Module):
    """torchvision's ResNet at stem width `base`: its stem, its `_make_layer`, its init.

    `_make_layer` reads `inplanes`, `dilation`, `groups`, `base_width` and `_norm_layer` from
    `self`; they are set here as `ResNet.__init__` sets them (with `inplanes` = `base` instead of
    64). `base_width` stays 64 (the bottleneck's 3×3 width is `planes`, as in resnet50).
    """

    def __init__(self, block, layers, base, num_classes):
        super().__init__()
        self._norm_layer = nn.BatchNorm2d
        self.inplanes = base
        self.dilation = 1
        self.groups = 1
        self.base_width = 64
        self.conv1 = nn.Conv2d(3, base, kernel_size=7, stride=2, padding=3, bias=False)
        self.bn1 = self._norm_layer(base)
        self.relu = nn.ReLU(inplace=True)
        self.maxpool = nn.MaxPool2d(kernel_size=3, stride=2, padding=1)
        self.layer1 = ResNet._make_layer(self, block, base, layers[0])
        self.layer2 = ResNet._make_layer(self, block, base * 2, layers[1], stride=2)
        self.layer3 = ResNet._make_layer(self, block, base * 4, layers[2], stride=2)
        self.layer4 = ResNet._make_layer(self, block, base * 8, layers[3], stride=2)
        self.avgpool = nn.AdaptiveAvgPool2d((1, 1))
        self.fc = nn.Linear(base * 8 * block.expansion, num_classes)
        # torchvision's init (ResNet.__init__, zero_init_residual=False).
        for m in self.modules():
            if isinstance(m, nn.Conv2d):
                nn.init.kaiming_normal_(m.weight, mode="fan_out", nonlinearity="relu")
            elif isinstance(m, (nn.BatchNorm2d, nn.GroupNorm)):
                nn.init.constant_(m.weight, 1)
                nn.init.constant_(m.bias, 0)

    def c4(self, x):
        """torchvision's `_forward_impl` up to layer3."""
        x = self.maxpool(self.relu(self.bn1(self.conv1(x))))
        return self.layer3(self.layer2(self.layer1(x)))

    def res5(self, c4):
        return self.layer4(c4)


def shapes(sd):
    return {k: tuple(v.shape) for k, v in sd.items()}


def check_width_one():
    for name, (ctor, block, layers, _) in NETS.items():
        ours = shapes(SmallResNet(block, layers, 64, 1000).state_dict())
        theirs = shapes(ctor().state_dict())
        assert ours == theirs, f"{name}: builder at width 1 differs from torchvision.models.{name}"
        assert list(ours) == list(theirs), f"{name}: state-dict order differs"
        print(f"{name}: width-1 builder = torchvision.models.{name}() ({len(ours)} tensors)")


def randomise(net, x, gen):
    """Random conv scales and BatchNorm parameters set around the real input statistics."""
    with torch.no_grad():
        for m in net.modules():
            if isinstance(m, nn.Conv2d):
                # log-uniform in [0.01, 3]: the BN input variances spread over ~1e-4…10.
                s = float(np.exp(np.log(0.01) + float(torch.rand((), generator=gen)) * np.log(300)))
                m.weight.mul_(s)

    # The last BN of each residual branch gets γ·0.3: the residual sum then grows slowly with
    # depth, so float32 rounding (torch's as much as ours) stays well below the test's tolerance
    # in the 16-block ResNet-50 (with γ ~ 1 torch's own float32 C4 is 1e-4 off float64).
    last = {id(b.bn3 if isinstance(b, Bottleneck) else b.bn2)
            for b in net.modules() if isinstance(b, (BasicBlock, Bottleneck))}

    def pre_hook(bn, args):
        (inp,) = args
        c = inp.shape[1]
        mean = inp.mean(dim=(0, 2, 3))
        var = inp.var(dim=(0, 2, 3))
        std = var.sqrt()
        with torch.no_grad():
            bn.running_mean.copy_(mean + 0.5 * std * torch.randn(c, generator=gen))
            bn.running_var.copy_(var * torch.exp(torch.empty(c).uniform_(-1.0, 1.0, generator=gen)))
            sign = torch.where(torch.rand(c, generator=gen) < 0.15, -1.0, 1.0)
            gamma = sign * torch.empty(c).uniform_(0.5, 1.5, generator=gen)
            bn.weight.copy_(gamma * (0.3 if id(bn) in last else 1.0))
            bn.bias.copy_(0.3 * torch.randn(c, generator=gen))

    # In eval mode the BNs run in order, so each sees its input as computed with the BNs before
    # it already set: every layer's activations stay O(1).
    hooks = [m.register_forward_pre_hook(pre_hook) for m in net.modules()
             if isinstance(m, nn.BatchNorm2d)]
    net.eval()
    with torch.no_grad():
        net.res5(net.c4(x))
    for h in hooks:
        h.remove()
    for m in net.modules():
        if isinstance(m, nn.BatchNorm2d):
            assert (m.running_var > 0).all()
    nbn = sum(isinstance(m, nn.BatchNorm2d) for m in net.modules())
    allvar = torch.cat([m.running_var for m in net.modules() if isinstance(m, nn.BatchNorm2d)])
    print(f"  {nbn} BatchNorms, running_var in [{allvar.min():.2e}, {allvar.max():.2e}], "
          f"{(allvar - 1).abs().lt(0.1).float().mean() * 100:.0f}% within 0.1 of 1")


def reference(net, x):
    """C4 and res5 in float64 from the float32 weights; res5 from the float32-rounded C4."""
    d = net.double().eval()
    with torch.no_grad():
        c4 = d.c4(x.double()).float()
        res5 = d.res5(c4.double()).float()
    net.float()
    return c4, res5


def sensitivity(net, x, c4):
    """What an eps of 0 or 1e-3, a missing block ReLU and (bottlenecks) the stride on the 1×1
    would change: each must exceed the tolerance many times.

    (The stem ReLU is not among them: it sits before a 3×3 max-pool, which at these widths
    almost always finds a positive value in its window, so dropping it may change nothing.)
    """
    out = {}
    for eps in (0.0, 1e-3):
        for m in net.modules():
            if isinstance(m, nn.BatchNorm2d):
                m.eps = eps
        out[f"eps {eps:g}"] = (reference(net, x)[0] - c4).abs().max().item()
    for m in net.modules():
        if isinstance(m, nn.BatchNorm2d):
            m.eps = 1e-5
    block = net.layer1[0]
    relu = block.relu
    block.relu = nn.Identity()
    out["no ReLU in layer1.0"] = (reference(net, x)[0] - c4).abs().max().item()
    block.relu = relu
    if isinstance(net.layer2[0], Bottleneck):
        # maskrcnn-benchmark's STRIDE_IN_1X1 (caffe2 "v1") instead of torchvision's v1.5.
        b = net.layer2[0]
        b.conv1.stride, b.conv2.stride = (2, 2), (1, 1)
        out["stride on the 1x1 in layer2.0"] = (reference(net, x)[0] - c4).abs().max().item()
        b.conv1.stride, b.conv2.stride = (1, 1), (2, 2)
    assert (reference(net, x)[0] - c4).abs().max().item() == 0.0
    for what, err in out.items():
        assert err > 10 * TOLERANCE, f"{what} changes C4 by only {err:.2e}"
    print("  C4 change with " + ", ".join(f"{k}: {v:.2e}" for k, v in out.items()))


def convert(src, dst):
    r = subprocess.run([sys.executable, CONVERTER, src, dst], capture_output=True, text=True)
    if r.returncode != 0:
        raise SystemExit(f"converter failed on {src}: {r.stderr.strip()}")
    return r.stdout.strip()


def main():
    ap = argparse.ArgumentParser(description="regenerate tests/fixtures/torchvision")
    ap.add_argument("--out", default=os.path.join(ROOT, "tests", "fixtures", "torchvision"))
    a = ap.parse_args()
    torch.manual_seed(SEED)
    torch.set_num_threads(1)
    torch.use_deterministic_algorithms(True)
    check_width_one()
    gen = torch.Generator().manual_seed(SEED)
    x = torch.randn(INPUT, generator=gen)
    tmp = tempfile.mkdtemp(prefix="evr-tv-fixture-")
    readme_rows = []
    try:
        for name, (_, block, layers, base) in NETS.items():
            print(f"{name}: stem {base}, blocks {layers}, {block.__name__}")
            net = SmallResNet(block, layers, base, num_classes=10)
            randomise(net, x, gen)
            c4, res5 = reference(net, x)
            print(f"  C4 {list(c4.shape)} |max| {c4.abs().max():.3g}, "
                  f"res5 {list(res5.shape)} |max| {res5.abs().max():.3g}")
            with torch.no_grad():
                f32 = ((net.eval().c4(x) - c4).abs().max().item(),
                       (net.res5(c4) - res5).abs().max().item())
            print(f"  torch float32 vs float64: C4 {f32[0]:.2e}, res5 {f32[1]:.2e}")
            assert max(f32) < TOLERANCE / 3, "fixture too ill-conditioned for float32"
            sensitivity(net, x, c4)
            sd = {k: v.detach().clone().contiguous() for k, v in net.state_dict().items()}
            tv = os.path.join(tmp, f"{name}.torchvision.safetensors")
            save_file(sd, tv)
            # The converter reads both input kinds to identical tensors.
            pth = os.path.join(tmp, f"{name}.pth")
            torch.save(sd, pth)
            a_out, b_out = os.path.join(tmp, "a.safetensors"), os.path.join(tmp, "b.safetensors")
            print("  " + convert(tv, a_out))
            convert(pth, b_out)
            ta, tb = load_file(a_out), load_file(b_out)
            assert sorted(ta) == sorted(tb)
            assert all(np.array_equal(ta[k], tb[k]) for k in ta), ".pth and safetensors differ"
            trunk = {k: v for k, v in sd.items()
                     if not k.startswith("fc.") and not k.endswith("num_batches_tracked")}
            assert sorted(ta) == sorted(trunk)
            assert all(np.array_equal(ta[k], trunk[k].numpy()) for k in ta)
            save_file({"input": x.contiguous(), "c4": c4.contiguous(), "res5": res5.contiguous()},
                      os.path.join(tmp, f"{name}.io.safetensors"))
            readme_rows.append(
                f"| `{name}` | {block.__name__} | {layers} | {base} (`backbone.width` "
                f"{base}/64) | {len(sd)} ({len(trunk)} after conversion) | {list(c4.shape)} | "
                f"{list(res5.shape)} | {f32[0]:.1e} / {f32[1]:.1e} |")
        os.makedirs(a.out, exist_ok=True)
        for name in NETS:
            for kind in ("torchvision", "io"):
                f = f"{name}.{kind}.safetensors"
                shutil.copyfile(os.path.join(tmp, f), os.path.join(a.out, f))
    finally:
        shutil.rmtree(tmp)
    with open(os.path.join(a.out, "README.md"), "w") as f:
        f.write(README.format(rows="\n".join(readme_rows), torch=torch.__version__,
                              tv=torchvision.__version__, input=list(INPUT), seed=SEED))
    total = sum(os.path.getsize(os.path.join(a.out, f)) for f in os.listdir(a.out))
    print(f"wrote {a.out} ({total / 1024:.0f} KiB)")


README = """# torchvision equivalence fixture

Small ResNets built from torchvision's own code (`torchvision.models.resnet.BasicBlock` /
`Bottleneck`, `ResNet._make_layer`, torchvision's stem and init) with randomised BatchNorm
parameters and statistics, and their outputs. `trainer/tests/torchvision.rs` converts each state
dict with `scripts/torchvision_to_safetensors.py`, loads it into our trunk through
`backbone::load_torchvision` and compares C4 and res5 (max abs error ≤ 1e-4, FrozenBN and
BatchNorm in eval mode).

| net | block | blocks | stem width | tensors | C4 | res5 | torch f32 err C4 / res5 |
|---|---|---|---|---|---|---|---|
{rows}

- `<net>.torchvision.safetensors`: the `state_dict()` exactly as torchvision gives it
  (torchvision names, `fc.*` with 10 classes and `*.num_batches_tracked` included), float32.
- `<net>.io.safetensors`: `input` {input} (float32, N(0,1)), `c4` = layer3's output (eval mode),
  `res5` = layer4 applied to `c4`; computed in float64 from the float32 weights, stored float32.
- "torch f32 err": how far torch's own float32 forward is from these references, the rounding
  floor any float32 implementation (ours included) is near.

Regenerated with torch {torch}, torchvision {tv}, seed {seed}:

    /tmp/tvenv/bin/python scripts/make_torchvision_fixture.py

(`/tmp/tvenv`: a scratch venv with `pip install torch torchvision safetensors numpy`; see the
script's docstring for what it checks before writing.)
"""

if __name__ == "__main__":
    main()
