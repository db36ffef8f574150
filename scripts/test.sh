#!/usr/bin/env bash
# The whole test suite from a fresh machine: setup, format check, clippy (warnings denied), tests.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
source scripts/test-env.sh
echo "==> cargo fmt --check" >&2
cargo fmt --all -- --check
echo "==> cargo clippy (warnings denied)" >&2
cargo clippy --workspace --all-targets --locked -- -D warnings
echo "==> cargo test" >&2
cargo test --workspace --locked --exclude evr-generator
# The generator's tests one at a time: each opens and drops its own lavapipe device, and the one
# SIGSEGV CI has seen (stop 33) killed this binary while they ran side by side. Its likely
# cause, an EGL context on a test thread, now runs on its own (tests/gl_backend.rs); one
# device at a time rules out the rest for ~10 s more.
cargo test -p evr-generator --locked -- --test-threads=1
