"""Shared paths: the repository's scenarios and the `mrs` binary the Rust side is checked against."""

import os
import pathlib
import shutil

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]
SCENARIOS = sorted((ROOT / "scenarios").glob("*.ron"))
assert SCENARIOS, f"no scenarios under {ROOT / 'scenarios'}"


@pytest.fixture(scope="session")
def mrs_bin() -> str:
    """The `mrs` command-line binary: $MRS_BIN (scripts/test-python.sh sets it to the one `cargo test`
    built), else target/debug/mrs or target/release/mrs of $CARGO_TARGET_DIR or the repository."""
    if os.environ.get("MRS_BIN"):
        return os.environ["MRS_BIN"]
    target = pathlib.Path(os.environ.get("CARGO_TARGET_DIR", ROOT / "target"))
    for candidate in (target / "debug" / "mrs", target / "release" / "mrs", shutil.which("mrs")):
        if candidate and pathlib.Path(candidate).is_file():
            return str(candidate)
    pytest.fail("no mrs binary: build it (cargo build) or set MRS_BIN")
