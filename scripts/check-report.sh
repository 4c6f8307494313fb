#!/usr/bin/env bash
# Open an HTML report in headless Chromium (Debian's package) and check that
# every plot rendered with a non-empty size and that the page logged no
# console error. Usage: scripts/check-report.sh REPORT.html [SCREENSHOT.png]
set -euo pipefail
report=$(realpath "$1")
shot=${2:-}
chromium=$(command -v chromium || command -v chromium-browser || true)
if [ -z "$chromium" ]; then
  echo "check-report: chromium is not installed (apt-get install chromium)" >&2
  exit 2
fi
flags=(--headless --no-sandbox --disable-gpu --disable-quic --no-first-run
       --disable-background-networking --disable-component-update --disable-sync
       --enable-logging=stderr --v=0 --virtual-time-budget=3000)
profile=$(mktemp -d)
trap 'rm -rf "$profile"' EXIT
dom=$("$chromium" "${flags[@]}" --user-data-dir="$profile/a" --dump-dom "file://$report" 2>"$profile/log")
expected=$(grep -o 'class="plot"' "$report" | wc -l)
rendered=$(printf '%s' "$dom" | grep -o 'data-plots-rendered="[0-9]*"' | grep -o '[0-9]*' || echo 0)
if grep -E 'CONSOLE|Uncaught' "$profile/log" >/dev/null; then
  echo "check-report: console messages in $report:" >&2
  grep -E 'CONSOLE|Uncaught' "$profile/log" >&2
  exit 1
fi
if printf '%s' "$dom" | grep -q 'data-error='; then
  echo "check-report: the page's check script failed" >&2
  exit 1
fi
if [ "$expected" -eq 0 ] || [ "$rendered" != "$expected" ]; then
  echo "check-report: $rendered of $expected plots rendered in $report" >&2
  exit 1
fi
if [ -n "$shot" ]; then
  "$chromium" "${flags[@]}" --user-data-dir="$profile/b" --window-size=1200,2400 --screenshot="$shot" "file://$report" 2>/dev/null
fi
echo "check-report: $report: $rendered of $expected plots rendered, no console errors"
