#!/usr/bin/env bash
# The Python package's checks (run by scripts/test.sh): provisions the pinned test venv (once, cached
# outside the clone), formats and lints the pyo3 crate, builds and installs the package, runs pytest:
# PettingZoo's API and seed tests on every scenario, the VecEnv tests (against the `mrs` binary that
# `cargo test` builds), located errors, and examples/ppo_predators.py on a tiny budget.
set -euo pipefail
cd "$(dirname "$0")/.."
source scripts/env.sh
venv="$(scripts/provision-python.sh)"
export PYO3_PYTHON="$venv/bin/python"
# python/ is a workspace of its own, whose default target dir would be python/target: share the root's,
# so the extension reuses the dependencies `cargo clippy` and `cargo test` built.
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$PWD/target}"
cargo fmt --manifest-path python/Cargo.toml --check
cargo clippy --manifest-path python/Cargo.toml --all-targets --locked -- -D warnings
# The dev profile: dependencies at opt-level 2 as in the root's test build, the simulator at 3
# (python/Cargo.toml).
wheels="$(mktemp -d)"
trap 'rm -rf "$wheels"' EXIT
"$venv/bin/maturin" build --quiet --manifest-path python/Cargo.toml --locked --profile dev --out "$wheels"
"$venv/bin/pip" install --quiet --disable-pip-version-check --force-reinstall --no-deps "$wheels"/mrs-*.whl
# The `mrs` binary the tests compare against: the one `cargo test` built (nothing to do after it).
cargo build --locked --profile test --bin mrs
export MRS_BIN="$CARGO_TARGET_DIR/debug/mrs"
"$venv/bin/python" -m pytest -q -p no:cacheprovider python/tests
