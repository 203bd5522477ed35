#!/usr/bin/env bash
# The whole test suite: provisions libtorch (once, cached) and a headless browser (once, for the HTML
# viewer test), then formatting, lints and tests, the Python package's included.
set -euo pipefail
cd "$(dirname "$0")/.."
source scripts/env.sh
# No incremental state: a one-off build of the whole suite gains nothing from it, and it held 1.4 GB of
# target/ (set CARGO_INCREMENTAL=1 to keep it when iterating with this script).
export CARGO_INCREMENTAL="${CARGO_INCREMENTAL:-0}"
scripts/provision-browser.sh
cargo fmt --check
cargo clippy --all-targets --locked -- -D warnings
cargo test --locked "$@"
# The Python package (python/): its lints, build and pytest suite, in a cached venv.
scripts/test-python.sh
# `mrs sweep --on slurm` against a real one-node Slurm (prints SKIPPED where Slurm cannot be installed).
scripts/test-slurm.sh
