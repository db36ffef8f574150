"""Loads a views dataset (stage 0's data, `evr views`) through its card, as a Hugging Face user
would, and checks its planes with numpy.

usage: load_views.py DIR

Checks that README.md's `views` features are the features the Parquet file declares, that
`datasets.load_dataset(DIR, "views", split="train")` has the manifest's rows, and that a row's
image, labels and depth decode at the camera's size (labels 8-bit below 20, depth 16-bit).
Prints one JSON line; exits non-zero on the first failure.
"""
import json
import os
import sys
import tempfile

os.environ.setdefault("HF_HUB_OFFLINE", "1")  # no network: everything is local
os.environ.setdefault("HF_DATASETS_OFFLINE", "1")

import numpy as np  # noqa: E402
import pyarrow.parquet as pq  # noqa: E402
import yaml  # noqa: E402
from datasets import Features, load_dataset  # noqa: E402


def main(d):
    manifest = json.load(open(os.path.join(d, "dataset.json")))
    text = open(os.path.join(d, "README.md"), encoding="utf-8").read()
    card = yaml.safe_load(text.split("---\n", 2)[1])
    (info,) = card["dataset_info"]
    assert info["config_name"] == "views", info["config_name"]
    first = manifest["files"][0]["name"]
    meta = pq.read_schema(os.path.join(d, first)).metadata[b"huggingface"]
    want = Features.from_dict(json.loads(meta)["info"]["features"])
    got = Features._from_yaml_list(info["features"])
    assert got == want, f"card features {got} != Parquet features {want}"
    rows = sum(f["rows"] for f in manifest["files"])
    cam = manifest["profile"]["camera"]
    with tempfile.TemporaryDirectory() as cache:
        ds = load_dataset(d, "views", split="train", cache_dir=cache)
        assert ds.num_rows == rows, (ds.num_rows, rows)
        r = ds[0]
        rgb = np.array(r["image"])
        labels = np.array(r["labels"])
        depth = np.array(r["depth_mm"])
        assert rgb.shape == (cam["height"], cam["width"], 3), rgb.shape
        assert labels.shape == (cam["height"], cam["width"]), labels.shape
        assert labels.dtype == np.uint8 and labels.max() < 20, (labels.dtype, labels.max())
        assert depth.shape == labels.shape and depth.max() > 0, (depth.shape, depth.max())
        houses = sorted(set(ds["house_id"]))
    print(json.dumps({"rows": ds.num_rows, "houses": houses, "depth_max_mm": int(depth.max())}))


if __name__ == "__main__":
    main(sys.argv[1])
