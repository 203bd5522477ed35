#!/usr/bin/env bash
# The whole test suite: provisions libtorch (once, cached) and a headless browser (once, for the HTML
# viewer test), then formatting, lints and tests, the Python package's included.
set -euo pipefail
cd "$(dirname "$0")/.."
source scripts/env.sh
scripts/provision-browser.sh
cargo fmt --check
cargo clippy --all-targets --locked -- -D warnings
cargo test --locked "$@"
# The Python package (python/): its lints, build and pytest suite, in a cached venv.
scripts/test-python.sh
# `mrs sweep --on slurm` against a real one-node Slurm (prints SKIPPED where Slurm cannot be installed).
scripts/test-slurm.sh
