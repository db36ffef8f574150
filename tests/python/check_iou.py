#!/usr/bin/env python3
"""Checks the generator's IoUs against pycocotools.

Usage: check_iou.py CASES_JSON

Each case holds two COCO RLEs `a`, `b` (same size), two boxes `box_a`, `box_b` ([x0, y0, x1, y1]),
an optional GT visible mask `visible` placed on the canvas (RLE, same size) and the values Rust
computed: `mask_iou` (`Mask::iou`), `box_iou` (`PixelBox::iou`) and `occ_iou`
(`Mask::invisible_parts(..).iou()`: the IoU of the invisible parts a ∖ V and b ∖ V, null when
b ∖ V is empty). Mask and box IoUs come from `pycocotools.mask.iou`, the invisible-part one
from the decoded masks. Exits non-zero on the first mismatch.
"""
import json
import sys

import numpy as np
from pycocotools import mask as mask_utils


def rle(r):
    return {"size": list(r["size"]), "counts": r["counts"].encode()}


def main():
    cases = json.load(open(sys.argv[1]))
    for k, c in enumerate(cases):
        a, b = rle(c["a"]), rle(c["b"])
        want = float(mask_utils.iou([a], [b], [0])[0][0])
        if mask_utils.area(a) + mask_utils.area(b) == 0:
            want = 0.0
        if abs(want - c["mask_iou"]) > 1e-6:
            sys.exit(f"check_iou.py: case {k}: mask IoU {c['mask_iou']} vs pycocotools {want}")
        xywh = lambda q: [q[0], q[1], q[2] - q[0], q[3] - q[1]]
        bw = float(mask_utils.iou([xywh(c["box_a"])], [xywh(c["box_b"])], [0])[0][0])
        if abs(bw - c["box_iou"]) > 1e-5:
            sys.exit(f"check_iou.py: case {k}: box IoU {c['box_iou']} vs pycocotools {bw}")
        if "visible" in c:
            p, g, v = (mask_utils.decode(rle(c[k])).astype(bool) for k in ("a", "b", "visible"))
            p_occ, o = p & ~v, g & ~v
            ow = None if o.sum() == 0 else int((p_occ & o).sum()) / int((p_occ | o).sum())
            got = c["occ_iou"]
            if (ow is None) != (got is None) or (ow is not None and abs(ow - got) > 1e-6):
                sys.exit(f"check_iou.py: case {k}: occluded IoU {got} vs {ow}")
    print(f"check_iou.py: OK: {len(cases)} cases")


if __name__ == "__main__":
    main()
