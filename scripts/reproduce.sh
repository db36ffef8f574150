#!/usr/bin/env bash
# The main job on a fresh machine: setup, release build, then `evr reproduce` on a profile
# (default `quick`) into data/<profile>; further arguments go to `evr reproduce`
# (e.g. `bash scripts/reproduce.sh paper --device cuda --precision bf16`).
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
PROFILE="${1:-quick}"
shift || true
# Headless Vulkan (lavapipe) wants a runtime dir; a box without a login session has none.
export XDG_RUNTIME_DIR="${XDG_RUNTIME_DIR:-/tmp/evr-xdg-$(id -u)}"
mkdir -p "$XDG_RUNTIME_DIR" && chmod 700 "$XDG_RUNTIME_DIR"
bash scripts/setup.sh
cargo run --release --locked -- reproduce --profile "$PROFILE" --out "data/$PROFILE" "$@"
# Table 1 as a PDF and a picture (pdflatex + pdftoppm, installed by setup.sh).
bash scripts/table-picture.sh "data/$PROFILE/results" "data/$PROFILE/results/table1.png"
