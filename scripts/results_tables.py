#!/usr/bin/env python3
"""Markdown tables for docs/results.md from an `evr reproduce` run's results/metrics.json:
Table 1 (seed-averaged model, 95 % instance intervals), the seed spread (mean ± sd of each
seed's own estimate), the within-model controls with intervals and per-seed values, and the
hard per-step curves of the moving rows. Usage: results_tables.py RUN_DIR"""
import json
import sys

M = ["class_acc", "box_iou", "mask_iou", "occ_iou"]
G = ["all", "easy", "hard"]


def pct(x, signed=False):
    return f"{x * 100:+.1f}" if signed else f"{x * 100:.1f}"


def main(run):
    m = json.load(open(f"{run}/results/metrics.json"))
    seeds = m.get("seeds") or {}
    spread = {r["name"]: r["metrics"] for r in seeds.get("rows", [])}
    cspread = {r["name"]: r["metrics"] for r in seeds.get("controls", [])}
    print("| Train | Test | " + " | ".join(f"{k} {g}" for k in M for g in G) + " |")
    print("|---|---|" + "---:|" * 12)
    for r in m["rows"]:
        cells = [pct(r["metrics"][k][g]["mean"]) for k in M for g in G]
        print(f"| {r['train']} | {r['test']} | " + " | ".join(cells) + " |")
    print()
    print("Intervals (all / hard) and seed sd:")
    print()
    print("| row | " + " | ".join(M) + " |")
    print("|---|" + "---|" * 4)
    for r in m["rows"] + m["control_rows"]:
        cells = []
        for k in M:
            parts = []
            for g in ("all", "hard"):
                e = r["metrics"][k][g]
                sd = spread.get(r["name"], {}).get(k, {}).get(g, {}).get("sd")
                s = f" sd {pct(sd)}" if sd is not None else ""
                parts.append(f"{pct(e['mean'])} [{pct(e['ci95'][0])}, {pct(e['ci95'][1])}]{s}")
            cells.append(" / ".join(parts))
        print(f"| {r['name']} | " + " | ".join(cells) + " |")
    print()
    print("| control | set | " + " | ".join(M) + " |")
    print("|---|---|" + "---|" * 4)
    for c in m["controls"]:
        for g in ("all", "hard"):
            cells = []
            for k in M:
                e = c["difference"][k].get(g)
                if not e:
                    cells.append("–")
                    continue
                ps = cspread.get(c["control"], {}).get(k, {}).get(g, {}).get("per_seed")
                seeds_s = " (" + " / ".join(pct(x, True) for x in ps) + ")" if ps else ""
                clear = e["ci95"][0] > 0 or e["ci95"][1] < 0
                body = f"{pct(e['mean'], True)} [{pct(e['ci95'][0], True)}, {pct(e['ci95'][1], True)}]"
                cells.append((f"**{body}**" if clear else body) + seeds_s)
            print(f"| {c['control'].replace(' - ', ' − ')} | {g} | " + " | ".join(cells) + " |")
    print()
    for r in m["rows"]:
        if r["test"] in ("PassivePath", "Passive"):
            continue
        for k in M[:3]:
            curve = r["per_step"][k]["hard"]
            if curve and curve[0] is not None:
                print(f"{r['name']} hard {k}: " + " ".join(pct(x) for x in curve))


if __name__ == "__main__":
    main(sys.argv[1])
