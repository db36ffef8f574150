#!/usr/bin/env bash
# Compiles a results folder's table1.tex into table1.pdf (pdflatex) and a cropped PNG (pdftoppm),
# the picture the README shows.   usage: scripts/table-picture.sh RESULTS_DIR OUT.png
set -euo pipefail
RESULTS="$(cd "$1" && pwd)"; OUT="$(realpath -m "$2")"
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
PY="${EVR_PYTHON:-$ROOT/.deps/venv/bin/python}"
WORK="$(mktemp -d)"; trap 'rm -rf "$WORK"' EXIT
cat > "$WORK/table1.tex" <<TEX
\documentclass{article}
\usepackage[paperwidth=20cm,paperheight=10cm,margin=0.3cm]{geometry}
\usepackage{booktabs,multirow}
\pagestyle{empty}
\begin{document}
\input{$RESULTS/table1.tex}
\end{document}
TEX
(cd "$WORK" && pdflatex -interaction=nonstopmode -halt-on-error table1.tex > pdflatex.log) \
  || { tail -20 "$WORK/pdflatex.log" >&2; exit 1; }
cp "$WORK/table1.pdf" "$RESULTS/table1.pdf"
pdftoppm -png -r 200 -singlefile "$WORK/table1.pdf" "$WORK/page"
# Crop to the ink with a margin (pdfcrop is not in Debian's base TeX packages).
"$PY" - "$WORK/page.png" "$OUT" <<'PYEOF'
import sys
from PIL import Image, ImageOps
im = Image.open(sys.argv[1]).convert("RGB")
box = ImageOps.invert(im).getbbox()
m = 16
im.crop((max(box[0] - m, 0), max(box[1] - m, 0), min(box[2] + m, im.width), min(box[3] + m, im.height))).save(sys.argv[2], optimize=True)
PYEOF
echo "wrote $RESULTS/table1.pdf and $OUT"
