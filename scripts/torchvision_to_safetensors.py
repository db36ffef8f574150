#!/usr/bin/env python3
"""Convert a torchvision ResNet state dict to the safetensors file `evr train --weights` reads.

Usage:
    torchvision_to_safetensors.py IN OUT [--arch resnet18|resnet34|resnet50]

IN is either
  * a `.pth` / `.pt` checkpoint (needs torch): a bare state dict, or a dict holding it under
    `state_dict` or `model` (e.g. torchvision's `resnet50-0676ba61.pth`, the file behind
    `ResNet50_Weights.IMAGENET1K_V1`), read with `torch.load(..., weights_only=True)`; or
  * a `.safetensors` file with torchvision names (e.g. timm's `resnet50.tv_in1k`
    `model.safetensors`), read with `safetensors.numpy` (numpy only, no torch).

OUT gets torchvision names without any prefix (`conv1.weight`, `layer1.0.bn1.running_var`, …),
contiguous float32: a `module.` prefix (DataParallel) is stripped, `fc.*` and
`*.num_batches_tracked` are dropped, and the remaining names and shapes must be exactly those of
the architecture (given by --arch or inferred from the names) at the stem width of `conv1`
(64 for torchvision's nets; `backbone.width` = stem/64 in the model config). The file is written to OUT.tmp
and renamed, so OUT is never half written. Errors are one line naming the file (and the tensor)
with exit code 1; success prints one line: tensors written and the architecture.
"""
import argparse
import os
import sys

import numpy as np

# Blocks per stage (layer1..layer4) and whether the blocks are bottlenecks.
ARCHS = {
    "resnet18": ([2, 2, 2, 2], False),
    "resnet34": ([3, 4, 6, 3], False),
    "resnet50": ([3, 4, 6, 3], True),
}


class ConvertError(Exception):
    pass


def _bn(prefix, c):
    return {f"{prefix}.{n}": (c,) for n in ("weight", "bias", "running_mean", "running_var")}


def expected_shapes(arch, base=64):
    """Name → shape of a torchvision ResNet state dict without `fc.*` / `num_batches_tracked`.

    `base` is the stem width (64 for torchvision's nets); stages have base·1, 2, 4, 8 planes.
    """
    blocks, bottleneck = ARCHS[arch]
    expansion = 4 if bottleneck else 1
    s = {"conv1.weight": (base, 3, 7, 7)}
    s.update(_bn("bn1", base))
    inplanes = base
    for li, n in enumerate(blocks):
        planes = base << li
        stride = 1 if li == 0 else 2
        for b in range(n):
            p = f"layer{li + 1}.{b}"
            if bottleneck:
                s[f"{p}.conv1.weight"] = (planes, inplanes, 1, 1)
                s.update(_bn(f"{p}.bn1", planes))
                s[f"{p}.conv2.weight"] = (planes, planes, 3, 3)
                s.update(_bn(f"{p}.bn2", planes))
                s[f"{p}.conv3.weight"] = (planes * 4, planes, 1, 1)
                s.update(_bn(f"{p}.bn3", planes * 4))
            else:
                s[f"{p}.conv1.weight"] = (planes, inplanes, 3, 3)
                s.update(_bn(f"{p}.bn1", planes))
                s[f"{p}.conv2.weight"] = (planes, planes, 3, 3)
                s.update(_bn(f"{p}.bn2", planes))
            if b == 0 and (stride != 1 or inplanes != planes * expansion):
                s[f"{p}.downsample.0.weight"] = (planes * expansion, inplanes, 1, 1)
                s.update(_bn(f"{p}.downsample.1", planes * expansion))
            inplanes = planes * expansion
    return s


def infer_arch(names):
    """The architecture whose block structure the names have (shapes are checked later)."""
    bottleneck = any(n.endswith(".conv3.weight") for n in names)
    counts = []
    for li in range(1, 5):
        idx = set()
        for n in names:
            parts = n.split(".")
            if parts[0] == f"layer{li}" and len(parts) > 1 and parts[1].isdigit():
                idx.add(int(parts[1]))
        counts.append(max(idx) + 1 if idx else 0)
    for arch, (blocks, bn) in ARCHS.items():
        if blocks == counts and bn == bottleneck:
            return arch
    raise ConvertError(
        f"block counts {counts} ({'bottleneck' if bottleneck else 'basic'} blocks) are not "
        f"torchvision resnet18/34/50; pass --arch to see the first mismatching tensor"
    )


def read_state(path):
    """Name → numpy array of IN."""
    if path.endswith(".safetensors"):
        try:
            from safetensors.numpy import load_file
        except ImportError as e:
            raise ConvertError(f"reading safetensors needs the `safetensors` package ({e})")
        try:
            return dict(load_file(path))
        except Exception as e:  # the library's own message, on one line
            first = (str(e).splitlines() or [""])[0]
            raise ConvertError(f"not a readable safetensors file ({type(e).__name__}: {first})")
    try:
        import torch
    except ImportError as e:
        raise ConvertError(f"reading a .pth/.pt file needs torch ({e}); or convert a .safetensors")
    try:
        obj = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as e:
        first = (str(e).splitlines() or [""])[0]
        raise ConvertError(f"torch.load failed ({type(e).__name__}: {first})")
    if isinstance(obj, dict):
        for key in ("state_dict", "model"):
            if key in obj and isinstance(obj[key], dict):
                obj = obj[key]
                break
    if not isinstance(obj, dict):
        raise ConvertError(f"holds a {type(obj).__name__}, not a state dict")
    out = {}
    for k, v in obj.items():
        if not isinstance(k, str) or not isinstance(v, torch.Tensor):
            raise ConvertError(f"entry `{k}` is a {type(v).__name__}, not a tensor")
        out[k] = v.detach().to("cpu").float().numpy() if v.is_floating_point() else v.numpy()
    return out


def convert(state, arch=None):
    """(arch, stem width, name → contiguous float32 array) of the trunk tensors of `state`."""
    kept = {}
    for name, t in state.items():
        if name.startswith("module."):
            name = name[len("module."):]
        if name.startswith("fc.") or name.endswith(".num_batches_tracked"):
            continue
        if name in kept:
            raise ConvertError(f"tensor `{name}` appears twice (with and without `module.`)")
        kept[name] = t
    if arch is None:
        arch = infer_arch(kept)
    # The stem width sets every shape: 64 in torchvision's nets; narrower nets (the test
    # fixtures, `backbone.width` < 1) are checked for the same structure at their width.
    conv1 = kept.get("conv1.weight")
    base = int(conv1.shape[0]) if conv1 is not None and conv1.ndim == 4 else 64
    want = expected_shapes(arch, base)
    for name in sorted(kept):
        if name not in want:
            raise ConvertError(f"tensor `{name}` is not in torchvision {arch}")
    for name in sorted(want):
        if name not in kept:
            raise ConvertError(f"tensor `{name}` of torchvision {arch} is missing")
        got = tuple(kept[name].shape)
        if got != want[name]:
            raise ConvertError(f"tensor `{name}` is {list(got)}, torchvision {arch} has "
                               f"{list(want[name])}")
        if not np.issubdtype(kept[name].dtype, np.floating):
            raise ConvertError(f"tensor `{name}` is {kept[name].dtype}, not floating point")
    out = {n: np.ascontiguousarray(kept[n], dtype=np.float32) for n in sorted(kept)}
    for name, t in out.items():
        if not np.isfinite(t).all():
            raise ConvertError(f"tensor `{name}` has non-finite values")
    return arch, base, out


def write(out_path, tensors):
    from safetensors.numpy import save_file

    tmp = out_path + ".tmp"
    try:
        save_file(tensors, tmp)
        os.replace(tmp, out_path)
    except Exception:
        if os.path.exists(tmp):
            os.remove(tmp)
        raise


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("input", metavar="IN")
    ap.add_argument("output", metavar="OUT")
    ap.add_argument("--arch", choices=sorted(ARCHS))
    a = ap.parse_args(argv)
    try:
        if not os.path.isfile(a.input):
            raise ConvertError("no such file")
        arch, base, tensors = convert(read_state(a.input), a.arch)
    except ConvertError as e:
        print(f"error: {a.input}: {e}", file=sys.stderr)
        return 1
    try:
        write(a.output, tensors)
    except Exception as e:
        first = (str(e).splitlines() or [""])[0]
        print(f"error: {a.output}: writing failed ({type(e).__name__}: {first})", file=sys.stderr)
        return 1
    width = "" if base == 64 else f" at stem width {base} (backbone.width {base / 64:g})"
    print(f"wrote {len(tensors)} tensors of torchvision {arch}{width} to {a.output}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
