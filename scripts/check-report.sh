#!/usr/bin/env bash
# Open an HTML report in headless Chromium (Debian's package) and check that
# every plot rendered with a non-empty size, at least 900 px wide, with no
# text below 11 px and no overlapping labels, and that the page logged no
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
# Here-strings, not pipes: with pipefail, `printf | grep -q` fails when
# grep stops reading early, which would hide a match.
rendered=$(grep -o 'data-plots-rendered="[0-9]*"' <<<"$dom" | grep -o '[0-9]*' || echo 0)
if grep -E 'CONSOLE|Uncaught' "$profile/log" >/dev/null; then
  echo "check-report: console messages in $report:" >&2
  grep -E 'CONSOLE|Uncaught' "$profile/log" >&2
  exit 1
fi
if grep -q 'data-error=' <<<"$dom"; then
  echo "check-report: the page's check failed:" >&2
  tr '\n' ' ' <<<"$dom" | grep -o 'data-error="[^"]*"' | sed 's/&quot;/"/g' | tr ';' '\n' | head -40 >&2
  echo >&2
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
