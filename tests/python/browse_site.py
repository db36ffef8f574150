#!/usr/bin/env python3
"""Drives `evr browse`'s static site in headless Chromium (Playwright) and checks it.

Usage: browse_site.py SITE DATASET_DIR SHOTS_DIR --instances N [--rows R]

SITE is the site folder (opened as file://SITE/index.html), DATASET_DIR the dataset it shows
(its instance tables are read with pyarrow for the expected counts), N the instance count the
caller expects (from dataset.json), R the number of Table 1 rows the run has (with --run; 0 or
absent: no run). Checks, on every page visited, that no console error, page error or failed
request happens, and:

- index: N of N rows; selecting a category shows exactly that category's instances (pyarrow's
  count) and puts it in the #hash; the hash alone restores the filter (a shared link); sorting
  by visibility orders the rows, twice reverses them; the split filter counts match pyarrow;
- an instance page of the test split: every image loads (naturalWidth > 0), each path has T+1
  frames and T actions, the map is there; with a run, its predictions section has R rows; the
  overlay toggles hide and show their overlays; the next/previous links work;
- with a run, the run page: figures load, Table 1 is shown.

Saves browse-index.png and browse-instance.png into SHOTS_DIR and, when the environment
variable EVR_SCREENSHOTS names a folder, there too. Exits non-zero on the first failure.
"""
import argparse
import collections
import glob
import json
import os
import shutil
import sys

import pyarrow.parquet as pq
from playwright.sync_api import sync_playwright

CHROMIUM_ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]


def fail(msg):
    print(f"browse_site.py: FAIL: {msg}", file=sys.stderr)
    sys.exit(1)


def check(cond, msg):
    if not cond:
        fail(msg)


def expected_counts(dataset):
    """(total, per category, per split) from the instance tables."""
    cats, splits, total = collections.Counter(), collections.Counter(), 0
    for f in sorted(glob.glob(os.path.join(dataset, "instances-*.parquet"))):
        t = pq.read_table(f, columns=["category", "split"])
        cats.update(t.column("category").to_pylist())
        splits.update(t.column("split").to_pylist())
        total += t.num_rows
    return total, cats, splits


def visible_rows(page):
    return page.locator("#instances tbody tr").count()


def all_images_loaded(page, what):
    page.wait_for_load_state("load")
    bad = page.evaluate(
        """() => Array.from(document.images)
              .filter(i => !(i.complete && i.naturalWidth > 0))
              .map(i => i.getAttribute('src'))"""
    )
    n = page.evaluate("() => document.images.length")
    check(not bad, f"{what}: {len(bad)} of {n} images did not load, e.g. {bad[:3]}")
    return n


def displayed(page, selector):
    return page.evaluate(
        "(s) => { const e = document.querySelector(s); return !!e && getComputedStyle(e).display !== 'none'; }",
        selector,
    )


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("site")
    ap.add_argument("dataset")
    ap.add_argument("shots")
    ap.add_argument("--instances", type=int, required=True)
    ap.add_argument("--rows", type=int, default=0)
    a = ap.parse_args()

    total, cats, splits = expected_counts(a.dataset)
    check(total == a.instances, f"the instance tables hold {total} rows, the caller expects {a.instances}")
    steps = json.load(open(os.path.join(a.dataset, "dataset.json")))["profile"]["nav"]["steps"]
    index_url = "file://" + os.path.abspath(os.path.join(a.site, "index.html"))
    os.makedirs(a.shots, exist_ok=True)
    extra = os.environ.get("EVR_SCREENSHOTS")

    problems = []

    def shot(page, name):
        path = os.path.join(a.shots, name)
        page.screenshot(path=path)
        if extra:
            os.makedirs(extra, exist_ok=True)
            shutil.copyfile(path, os.path.join(extra, name))

    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path="/usr/bin/chromium", args=CHROMIUM_ARGS, headless=True)
        context = browser.new_context(viewport={"width": 1280, "height": 860}, device_scale_factor=1)
        page = context.new_page()
        page.set_default_timeout(30000)
        page.on("console", lambda m: problems.append(f"console {m.type}: {m.text} ({page.url})") if m.type == "error" else None)
        page.on("pageerror", lambda e: problems.append(f"page error: {e} ({page.url})"))
        page.on("requestfailed", lambda r: problems.append(f"request failed: {r.url}: {r.failure}"))

        # --- index
        page.goto(index_url)
        page.wait_for_function(f"document.querySelectorAll('#instances tbody tr').length === {total}")
        count = page.inner_text("#count")
        check(count.startswith(f"{total} of {total} instances"), f"count says {count!r}, want {total} of {total}")
        all_images_loaded(page, "index")
        shot(page, "browse-index.png")

        cat, n_cat = sorted(cats.items())[0]
        page.select_option("#f-category", cat)
        page.wait_for_function(f"document.querySelectorAll('#instances tbody tr').length === {n_cat}")
        got = page.eval_on_selector_all("#instances tbody tr", "rs => rs.map(r => r.dataset.category)")
        check(got == [cat] * n_cat, f"category {cat}: rows {got}, want {n_cat} × {cat}")
        check(page.inner_text("#count").startswith(f"{n_cat} of {total}"), f"count after the filter: {page.inner_text('#count')!r}")
        url = page.url
        check(f"category={cat}" in url, f"the filter is not in the URL: {url}")
        # The link alone restores the filter.
        page.goto("about:blank")
        page.goto(url)
        page.wait_for_function(f"document.querySelectorAll('#instances tbody tr').length === {n_cat}")
        check(page.input_value("#f-category") == cat, "the filter select does not show the hash's category")

        page.click("#f-reset")
        page.wait_for_function(f"document.querySelectorAll('#instances tbody tr').length === {total}")
        for split, n in sorted(splits.items()):
            page.select_option("#f-split", split)
            check(visible_rows(page) == n, f"split {split}: {visible_rows(page)} rows, want {n}")
        page.click("#f-reset")

        page.click("th[data-key=visibility]")
        vis = [float(x) for x in page.eval_on_selector_all("#instances tbody tr td:nth-child(6)", "ts => ts.map(t => t.textContent)")]
        check(len(vis) == total and vis == sorted(vis), f"visibility not ascending: {vis}")
        page.click("th[data-key=visibility]")
        vis2 = [float(x) for x in page.eval_on_selector_all("#instances tbody tr td:nth-child(6)", "ts => ts.map(t => t.textContent)")]
        check(vis2 == sorted(vis, reverse=True), f"visibility not descending: {vis2}")
        check("sort=visibility" in page.url and "desc=1" in page.url, f"sort not in the URL: {page.url}")
        page.click("#f-reset")

        # --- an instance page of the test split (the one the run predicts)
        page.select_option("#f-split", "test")
        first = page.locator("#instances tbody tr a").first
        inst_id = first.inner_text()
        first.click()
        page.wait_for_load_state("load")
        check(page.inner_text("h1") == inst_id, f"instance page shows {page.inner_text('h1')!r}, want {inst_id!r}")
        n_img = all_images_loaded(page, f"instance {inst_id}")
        check(displayed(page, "#map"), "no map")
        paths = page.eval_on_selector_all(
            "section.path",
            "ss => ss.map(s => [s.dataset.kind, s.querySelectorAll('figure.frame').length, s.querySelectorAll('ol.actions li').length])",
        )
        check(paths, "no paths on the instance page")
        for kind, frames, actions in paths:
            check(frames == steps + 1, f"{kind} path: {frames} frames, want {steps + 1}")
            check(actions == steps, f"{kind} path: {actions} actions, want {steps}")
        kinds = {k for k, _, _ in paths}
        check("shortest" in kinds, f"no shortest path: {kinds}")
        if a.rows:
            check("active" in kinds, f"the run's rollout gives an active path, the page has {kinds}")
            check(page.locator("#predictions").count() == 1, "no predictions section with --run")
            rows = page.eval_on_selector_all("#predictions section.pred-row", "ss => ss.map(s => s.dataset.row)")
            check(len(rows) == a.rows, f"{len(rows)} prediction rows ({rows}), want {a.rows}")
            check(page.locator("#predictions table.ious").count() >= a.rows, "no IoU tables")
            check(page.locator("#predictions .pbox").count() > 0, "no predicted boxes drawn")
        else:
            check(page.locator("#predictions").count() == 0, "a predictions section without --run")

        # Overlay toggles: unticking hides, ticking shows again.
        for ov in ["amask", "vbox"] + (["pbox"] if a.rows else []):
            sel = f".cv .{ov}"
            check(page.locator(sel).count() > 0, f"no {ov} overlay on the page")
            check(displayed(page, sel), f"{ov} hidden before toggling")
            page.uncheck(f"input[data-overlay={ov}]")
            check(not displayed(page, sel), f"{ov} still shown after unticking")
            page.check(f"input[data-overlay={ov}]")
            check(displayed(page, sel), f"{ov} not shown after ticking again")
        page.evaluate("window.scrollTo(0, 0)")
        shot(page, "browse-instance.png")

        # Neighbours.
        if page.locator("#next").count():
            page.click("#next")
            page.wait_for_load_state("load")
            check(page.inner_text("h1") != inst_id, "the next link stays on the same instance")
            all_images_loaded(page, "next instance")
            page.go_back()
            page.wait_for_load_state("load")
        page.click("#to-index")
        page.wait_for_function(f"document.querySelectorAll('#instances tbody tr').length === {total}")

        # --- the run page
        if a.rows:
            page.click("#to-run")
            page.wait_for_load_state("load")
            figs = all_images_loaded(page, "run page")
            check(figs > 0, "the run page shows no figures")
            check("toprule" in page.inner_text("#table1 pre"), "Table 1 is not on the run page")

        browser.close()

    check(not problems, "problems in the browser:\n  " + "\n  ".join(problems))
    print(f"browse_site.py: OK: {total} instances, {cat} filter {n_cat}, instance {inst_id}: {n_img} images, {len(paths)} paths")


if __name__ == "__main__":
    main()
