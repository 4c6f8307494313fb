#!/usr/bin/env bash
# Build the hexcal command as a static executable, linked with glibc's
# static C library (linux-gnu hosts only). It computes the same bytes as
# the dynamic build of `cargo build --release`, and starts 0.4 to 0.7 ms
# sooner on the project's VM: no dynamic loader, no shared libraries to
# map and bind (BENCHMARKS.md, "Start-up and page faults"). That matters
# for small problems run one process each, from scripts or a measurement
# cell.
# Usage: scripts/build-static.sh [OUT]   (default OUT: target/static/hexcal)
# Extra cargo flags can be passed in CARGO_FLAGS; RUSTFLAGS is kept.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
out="${1:-$root/target/static/hexcal}"

host="$(rustc -vV | sed -n 's/^host: //p')"
case "$host" in
  *-linux-gnu) ;;
  *)
    echo "build-static.sh: the host is $host; a static glibc build needs a *-linux-gnu host" >&2
    echo "(elsewhere, use the ordinary build: cargo build --release)" >&2
    exit 2
    ;;
esac
cc="${CC:-cc}"
if ! command -v "$cc" >/dev/null 2>&1; then
  echo "build-static.sh: no C compiler driver ($cc) to link with" >&2
  exit 2
fi
libc_a="$("$cc" -print-file-name=libc.a)"
if [ "$libc_a" = "libc.a" ] || [ ! -f "$libc_a" ]; then
  echo "build-static.sh: glibc's static library (libc.a) is missing;" \
    "install it (Debian and Ubuntu: apt-get install libc6-dev)" >&2
  exit 2
fi

# With an explicit --target, RUSTFLAGS reach the target's crates only, not
# the build scripts and procedural macros, which must stay dynamic.
# shellcheck disable=SC2086
RUSTFLAGS="${RUSTFLAGS:-} -C target-feature=+crt-static" \
  cargo build --manifest-path "$root/Cargo.toml" --release --bin hexcal \
  --target "$host" ${CARGO_FLAGS:-}
built="$root/target/$host/release/hexcal"
if command -v readelf >/dev/null 2>&1; then
  if LC_ALL=C readelf -d "$built" | grep -q '(NEEDED)'; then
    echo "build-static.sh: $built still needs shared libraries:" >&2
    LC_ALL=C readelf -d "$built" | grep '(NEEDED)' >&2
    exit 1
  fi
else
  echo "build-static.sh: readelf not found; not checked that $built is static" >&2
fi
mkdir -p "$(dirname "$out")"
cp "$built" "$out.tmp.$$"
mv "$out.tmp.$$" "$out"
echo "$out"
