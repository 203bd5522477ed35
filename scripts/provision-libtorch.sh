#!/usr/bin/env bash
# Provisions PyTorch 2.13.0 (the libtorch that tch 0.26 needs) once, in a cache outside the clone,
# and prints the directory to use as LIBTORCH. Safe to run again: it does nothing when the cache is ready.
set -euo pipefail
cache="${MRS_CACHE:-$HOME/.cache/mrs}"
venv="$cache/torch-2.13.0"
if [ ! -f "$venv/.ready" ]; then
  mkdir -p "$cache"
  python3 -m venv "$venv" >&2
  "$venv/bin/pip" install --quiet --no-cache-dir torch==2.13.0 >&2
  touch "$venv/.ready"
fi
"$venv/bin/python" -c 'import os, torch; print(os.path.dirname(torch.__file__))' 2>/dev/null
