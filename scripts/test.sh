#!/usr/bin/env bash
# The whole test suite: provisions libtorch (once, cached) and a headless browser (once, for the HTML
# viewer test), then formatting, lints and tests.
set -euo pipefail
cd "$(dirname "$0")/.."
source scripts/env.sh
scripts/provision-browser.sh
cargo fmt --check
cargo clippy --all-targets --locked -- -D warnings
cargo test --locked "$@"
# `mrs sweep --on slurm` against a real one-node Slurm (prints SKIPPED where Slurm cannot be installed).
scripts/test-slurm.sh
