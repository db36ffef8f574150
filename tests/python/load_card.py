"""Loads a generated dataset through its card, as a Hugging Face user would.

usage: load_card.py DIR

Checks that README.md's `dataset_info.features` are exactly the features the Parquet files
declare, that `datasets.load_dataset(DIR, "episodes")` gives the card's splits with the
manifest's row counts and frames decoded as images of the profile's size, and that the
`instances` config loads too. Prints one JSON line; exits non-zero on the first failure.
"""
import json
import os
import sys
import tempfile

os.environ.setdefault("HF_HUB_OFFLINE", "1")  # no network: everything is local
os.environ.setdefault("HF_DATASETS_OFFLINE", "1")

import pyarrow.parquet as pq  # noqa: E402
import yaml  # noqa: E402
from datasets import Features, load_dataset  # noqa: E402
from PIL import Image  # noqa: E402

HF_SPLIT = {"train": "train", "val": "validation", "test": "test"}


def front_matter(path):
    text = open(path, encoding="utf-8").read()
    assert text.startswith("---\n"), f"{path}: no YAML front matter"
    return yaml.safe_load(text.split("---\n", 2)[1])


def main(d):
    manifest = json.load(open(os.path.join(d, "dataset.json")))
    card = front_matter(os.path.join(d, "README.md"))
    rows = {}
    first = {}
    for f in manifest["files"]:
        key = (f["table"], HF_SPLIT[f["split"]])
        rows[key] = rows.get(key, 0) + f["rows"]
        first.setdefault(f["table"], f["name"])
    infos = {i["config_name"]: i for i in card["dataset_info"]}
    out = {}
    for table in ("episodes", "instances"):
        meta = pq.read_schema(os.path.join(d, first[table])).metadata[b"huggingface"]
        want = Features.from_dict(json.loads(meta)["info"]["features"])
        got = Features._from_yaml_list(infos[table]["features"])
        assert got == want, f"{table}: card features {got} != Parquet features {want}"
        for s in infos[table]["splits"]:
            assert s["num_examples"] == rows[(table, s["name"])], (table, s)
    cam = manifest["profile"]["camera"]
    steps = manifest["profile"]["nav"]["steps"]
    with tempfile.TemporaryDirectory() as cache:
        eps = load_dataset(d, "episodes", cache_dir=cache)
        want_splits = sorted(s for (t, s) in rows if t == "episodes")
        assert sorted(eps.keys()) == want_splits, (sorted(eps.keys()), want_splits)
        for s in want_splits:
            assert eps[s].num_rows == rows[("episodes", s)], (s, eps[s].num_rows)
        ep = eps["test"][0]
        frames = ep["frames"]
        assert len(frames) == steps + 1, len(frames)
        assert all(isinstance(im, Image.Image) for im in frames), type(frames[0])
        assert frames[0].size == (cam["width"], cam["height"]), frames[0].size
        assert len(ep["actions"]) == steps and len(ep["amodal_box"][0]) == 4
        test = load_dataset(d, "instances", split="test", cache_dir=cache)
        assert test.num_rows == rows[("instances", "test")], test.num_rows
        out = {s: eps[s].num_rows for s in want_splits}
        out["instances_test"] = test.num_rows
        out["frame_size"] = list(frames[0].size)
    print(json.dumps(out))


if __name__ == "__main__":
    main(sys.argv[1])
