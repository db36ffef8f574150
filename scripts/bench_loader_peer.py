#!/usr/bin/env python3
"""The peer of `evr bench loader`: read the same episode shards with pyarrow and decode their
frames with Pillow on N threads (Pillow releases the GIL while decoding), as a Python data
loader would. Prints one JSON line: {"decoded_frames_per_second": ..., ...}."""
import argparse
import io
import json
import sys
import time
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pyarrow.parquet as pq
from PIL import Image


def decode(b):
    return np.asarray(Image.open(io.BytesIO(b)).convert("RGB"))


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("data")
    ap.add_argument("--split", default="train")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--frames", type=int, default=2000, help="stop after this many frames")
    a = ap.parse_args()
    meta = json.load(open(f"{a.data}/dataset.json"))
    files = [f["name"] for f in meta["files"] if f["table"] == "episodes" and f["split"] == a.split]
    t = time.perf_counter()
    n = 0
    with ThreadPoolExecutor(a.threads) as pool:
        for name in files:
            pf = pq.ParquetFile(f"{a.data}/{name}")
            for g in range(pf.num_row_groups):
                col = pf.read_row_group(g, columns=["frames"]).column("frames").to_pylist()
                frames = [f["bytes"] for ep in col for f in ep]
                for img in pool.map(decode, frames):
                    assert img.ndim == 3
                n += len(frames)
                if n >= a.frames:
                    break
            if n >= a.frames:
                break
    s = time.perf_counter() - t
    print(json.dumps({"peer": "pyarrow+Pillow", "threads": a.threads, "frames": n,
                      "seconds": s, "decoded_frames_per_second": n / s}))


if __name__ == "__main__":
    sys.exit(main())
