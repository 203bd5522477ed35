#!/usr/bin/env bash
# Provisions a headless browser for the HTML viewer test (tests/cli/render_browser.rs): Debian's
# chromium, installed once with apt-get when `chromium` is not on PATH (needs root, as on CI). Quiet and
# idempotent: prints nothing when chromium is already there. MRS_CHROMIUM, when set, names the browser
# to use instead and skips the install.
set -euo pipefail
if [[ -n "${MRS_CHROMIUM:-}" ]] || command -v chromium >/dev/null 2>&1; then
  exit 0
fi
if [[ $(id -u) -ne 0 ]]; then
  echo "provision-browser: chromium is not on PATH; install it (apt-get install chromium) or set MRS_CHROMIUM" >&2
  exit 1
fi
echo "provision-browser: installing chromium (apt-get) for the HTML viewer test" >&2
export DEBIAN_FRONTEND=noninteractive
log="$(mktemp)"
if ! { apt-get update -qq && apt-get install -y -qq --no-install-recommends chromium; } >"$log" 2>&1; then
  cat "$log" >&2
  exit 1
fi
rm -f "$log"
command -v chromium >/dev/null
