"""python/Cargo.lock pins every package it shares with the root's Cargo.lock at the root's version, so the
extension is built from the same dependencies as `mrs` (and reuses the root build's artifacts)."""

import re

from conftest import ROOT


def packages(path):
    """The (name, version) of every `[[package]]` of a Cargo.lock."""
    return set(re.findall(r'^\[\[package\]\]\nname = "([^"]+)"\nversion = "([^"]+)"', path.read_text(), re.M))


def test_the_extension_lock_agrees_with_the_root_lock():
    root, ext = packages(ROOT / "Cargo.lock"), packages(ROOT / "python" / "Cargo.lock")
    # The extension's own packages: the crate, pyo3 and what only pyo3 needs.
    own = {"mrs-python", "pyo3", "pyo3-build-config", "pyo3-ffi", "pyo3-macros", "pyo3-macros-backend"}
    differing = sorted(p for p in ext - root if p[0] not in own | {"target-lexicon"})
    assert ("mrs-python", "0.1.0") in ext and any(name == "pyo3" for name, _ in ext)
    assert not differing, (
        f"python/Cargo.lock differs from Cargo.lock on {differing}: refresh it with "
        "`cp Cargo.lock python/Cargo.lock && cargo tree --manifest-path python/Cargo.toml >/dev/null`"
    )
