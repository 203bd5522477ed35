#!/usr/bin/env bash
# Provisions the Python test venv once, in a cache outside the clone, and prints its directory: the pinned
# packages of python/requirements-test.txt, plus the libtorch venv's site-packages (torch 2.13.0) on its
# path, so `import torch` and the `mrs` extension load one and the same libtorch. Safe to run again: it
# does nothing when the cache is ready; a changed requirements file makes a new venv.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
cache="${MRS_CACHE:-$HOME/.cache/mrs}"
libtorch="$("$root/scripts/provision-libtorch.sh")"   # .../torch-2.13.0/lib/pythonX.Y/site-packages/torch
reqs="$root/python/requirements-test.txt"
tag="$(sha256sum "$reqs" | cut -c1-12)"
venv="$cache/python-$tag"
if [ ! -f "$venv/.ready" ]; then
  rm -rf "$venv"
  python3 -m venv "$venv" >&2
  site="$("$venv/bin/python" -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])')"
  dirname "$libtorch" > "$site/mrs-libtorch-venv.pth"
  "$venv/bin/pip" install --quiet --no-cache-dir --disable-pip-version-check -r "$reqs" >&2
  touch "$venv/.ready"
fi
echo "$venv"
