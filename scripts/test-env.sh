# Sourced by scripts/test.sh and scripts/test-portability.sh from the repository root: the
# one-time setup, then the environment every test runs in.
bash scripts/setup.sh
export EVR_PYTHON="$PWD/.deps/venv/bin/python"
# lavapipe wants a private runtime dir (otherwise it prints a harmless warning per device).
export XDG_RUNTIME_DIR="${XDG_RUNTIME_DIR:-/tmp/evr-xdg-$(id -u)}"
mkdir -p "$XDG_RUNTIME_DIR" && chmod 700 "$XDG_RUNTIME_DIR"
