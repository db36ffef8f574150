#!/usr/bin/env bash
# One-time (idempotent) setup of a fresh Debian 12 machine for evr, run as root.
#   - Debian packages: headless wgpu on CPU (lavapipe Vulkan + EGL/GL), LaTeX for the result tables
#   - a CPU libtorch 2.13.0 assembled from PyPI wheels into .deps/libtorch
#     (skipped when LIBTORCH or LIBTORCH_USE_PYTORCH already points at one, e.g. a CUDA build)
#   - a Python virtual environment .deps/venv with pyarrow & co. for the interop tests
# Quick when already done; fails loudly naming the step that failed.
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
DEPS="$ROOT/.deps"
TORCH_VERSION="2.13.0"
mkdir -p "$DEPS"

step() { echo "==> setup: $*" >&2; }
fail() { echo "setup FAILED at step: $CURRENT_STEP" >&2; }
CURRENT_STEP="start"
trap fail ERR

# ---------------------------------------------------------------- Debian packages
CURRENT_STEP="debian packages"
APT_PACKAGES=(
  mesa-vulkan-drivers libvulkan1                 # lavapipe: Vulkan on llvmpipe
  libegl1 libegl-mesa0 libgl1-mesa-dri libgles2  # GL/EGL fallback backend, headless
  libturbojpeg0-dev pkg-config                   # libjpeg-turbo for the shards' JPEG frames
  unzip ca-certificates
  fonts-dejavu-core                              # the figures' text (plotters, ab_glyph)
  librsvg2-bin                                   # rsvg-convert: the figures' SVG → PDF
  texlive-latex-base texlive-latex-recommended texlive-latex-extra  # booktabs, multirow
  poppler-utils                                  # pdftoppm: table1.pdf → the README's picture
  chromium                                       # headless browser test of `evr browse`'s site
)
missing=()
for p in "${APT_PACKAGES[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  step "installing Debian packages: ${missing[*]}"
  SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO="sudo"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
else
  step "Debian packages present"
fi

# ---------------------------------------------------------------- libtorch
CURRENT_STEP="libtorch $TORCH_VERSION"
if [ -n "${LIBTORCH_USE_PYTORCH:-}" ]; then
  step "LIBTORCH_USE_PYTORCH set: using the Python torch install"
elif [ -n "${LIBTORCH:-}" ] && [ "${LIBTORCH}" != "$DEPS/libtorch" ] && [ "${LIBTORCH}" != ".deps/libtorch" ]; then
  [ -d "$LIBTORCH/lib" ] || { echo "LIBTORCH=$LIBTORCH has no lib/ folder" >&2; false; }
  step "LIBTORCH set: using $LIBTORCH"
elif [ "$(cat "$DEPS/libtorch/build-version" 2>/dev/null)" = "$TORCH_VERSION" ] && [ -f "$DEPS/libtorch/lib/libtorch_cpu.so" ]; then
  step "CPU libtorch $TORCH_VERSION present in .deps/libtorch"
else
  step "assembling a CPU libtorch $TORCH_VERSION from PyPI wheels (torch's CUDA wheels are not needed)"
  WHEELS="$DEPS/wheels"
  mkdir -p "$WHEELS"
  python3 -m pip download -q --no-deps -d "$WHEELS" \
    "torch==$TORCH_VERSION" nvidia-cuda-runtime==13.0.96 nvidia-cuda-cupti==13.0.85
  TMP="$DEPS/libtorch.tmp"
  rm -rf "$TMP" && mkdir -p "$TMP/unz" "$TMP/libtorch/lib"
  TORCH_WHL=$(ls "$WHEELS"/torch-"$TORCH_VERSION"-*.whl | head -n1)
  unzip -q -o "$TORCH_WHL" 'torch/include/*' 'torch/lib/libtorch_cpu.so' 'torch/lib/libc10.so' \
    'torch/lib/libgomp*' 'torch/lib/libshm.so' -d "$TMP/unz"
  mv "$TMP/unz/torch/include" "$TMP/libtorch/include"
  cp "$TMP"/unz/torch/lib/* "$TMP/libtorch/lib/"
  for w in "$WHEELS"/nvidia_cuda_runtime-*.whl "$WHEELS"/nvidia_cuda_cupti-*.whl; do
    unzip -q -o "$w" -d "$TMP/unz/nv"
  done
  find "$TMP/unz/nv" \( -name 'libcudart.so.13*' -o -name 'libcupti.so.13*' \) -exec cp {} "$TMP/libtorch/lib/" \;
  # libtorch.so in the wheel is a shim needing libtorch_cuda.so; a linker script points at the CPU lib.
  echo 'INPUT(AS_NEEDED(libtorch_cpu.so))' > "$TMP/libtorch/lib/libtorch.so"
  echo "$TORCH_VERSION" > "$TMP/libtorch/build-version"
  rm -rf "$TMP/unz"
  if ldd "$TMP/libtorch/lib/libtorch_cpu.so" | grep -q "not found"; then
    ldd "$TMP/libtorch/lib/libtorch_cpu.so" | grep "not found" >&2; false
  fi
  rm -rf "$DEPS/libtorch" && mv "$TMP/libtorch" "$DEPS/libtorch" && rm -rf "$TMP"
  step "libtorch ready in .deps/libtorch ($(du -sh "$DEPS/libtorch" | cut -f1))"
fi

# ---------------------------------------------------------------- Python venv (interop tests)
CURRENT_STEP="python venv"
PY_PACKAGES=(pyarrow pycocotools numpy pillow pandas datasets safetensors playwright)
VENV="$DEPS/venv"
if [ ! -x "$VENV/bin/python" ]; then
  step "creating .deps/venv"
  python3 -m venv "$VENV"
fi
if ! "$VENV/bin/python" -c "import pyarrow, pycocotools, numpy, PIL, pandas, datasets, safetensors, playwright" 2>/dev/null; then
  step "installing Python packages: ${PY_PACKAGES[*]}"
  "$VENV/bin/python" -m pip install -q "${PY_PACKAGES[@]}"
else
  step "Python packages present"
fi

# ---------------------------------------------------------------- runtime dir for lavapipe
CURRENT_STEP="done"
trap - ERR
step "ok"
