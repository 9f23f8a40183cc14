#!/usr/bin/env bash
# Screenshot of a report page with headless Chromium (Debian's chromium package):
#   scripts/screenshot.sh runs/NAME/report.html out.png [WIDTH] [HEIGHT]
set -euo pipefail
page=$(realpath "$1"); out=$2; w=${3:-1280}; h=${4:-2400}
profile=$(mktemp -d)
trap 'rm -rf "$profile"' EXIT
chromium --headless --no-sandbox --disable-gpu --no-first-run --disable-background-networking \
  --disable-component-update --disable-sync --user-data-dir="$profile" --window-size="$w,$h" \
  --virtual-time-budget=5000 --screenshot="$(realpath -m "$out")" "file://$page" 2>/dev/null
