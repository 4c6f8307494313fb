#!/usr/bin/env bash
# hexcal against two peers on the same files: an M-I calibration written
# with Ceres Solver (benches/peers/ceres, C++, auto-diff, one residual block
# per leg and pose, dense normal Cholesky) and with scipy least_squares
# (benches/peers/scipy, finite differences). For 16, 1,000, 20,000 and
# 100,000 noise-free poses it times the three whole processes, checks that
# they reach the same parameters (within 1e-6 mm and deg), and prints the
# time and memory ratios of this one run. Installs what is missing
# (Debian's libceres-dev and libtomlplusplus-dev, PyPI's numpy and scipy).
# Usage: scripts/compare-peers.sh [OUT_DIR] [SIZES...]
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
out="${1:-$root/target/peers}"
shift || true
sizes=("$@")
[ ${#sizes[@]} -gt 0 ] || sizes=(16 1000 20000 100000)
mkdir -p "$out"

need_apt=()
[ -f /usr/include/ceres/ceres.h ] || need_apt+=(libceres-dev)
[ -f /usr/include/toml++/toml.h ] || need_apt+=(libtomlplusplus-dev)
command -v g++ >/dev/null 2>&1 || need_apt+=(g++)
[ -x /usr/bin/time ] || need_apt+=(time)
command -v python3 >/dev/null 2>&1 || need_apt+=(python3 python3-pip)
if [ ${#need_apt[@]} -gt 0 ]; then
  echo "installing ${need_apt[*]}" >&2
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -qq >/dev/null
  apt-get install -y -qq "${need_apt[@]}" >/dev/null
fi
python3 -c "import numpy, scipy" 2>/dev/null || python3 -m pip install -q numpy scipy

echo "building hexcal and the Ceres peer" >&2
(cd "$root" && cargo build --release --quiet)
hexcal="$root/target/release/hexcal"
g++ -O2 -std=c++17 "$root/benches/peers/ceres/m1.cc" -I/usr/include/eigen3 -lceres -lglog \
  -o "$out/ceres-m1"

# The same files for everyone: the example robot, an actual robot without
# U-joint defects (M-I's model has none), noise-free data.
"$hexcal" example-robot --out "$out/nominal.toml"
"$hexcal" perturb --robot "$out/nominal.toml" --seed 1 --keep 'd*' 'beta*' --out "$out/actual.toml"

# run NAME LOG CMD...: whole-process wall time (s, the median of 5 runs
# below 20,000 poses) and peak memory (MiB).
run() {
  local name="$1" log="$2"
  shift 2
  local reps=1 times=()
  [ "$n" -lt 20000 ] && reps=5
  for _ in $(seq "$reps"); do
    local t0 t1
    t0=$(date +%s%N)
    /usr/bin/time -f "%M" -o "$out/$name.time" "$@" > "$out/$name.out" 2> "$log"
    t1=$(date +%s%N)
    times+=($(( (t1 - t0) / 1000 )))
  done
  local median
  median=$(printf '%s\n' "${times[@]}" | sort -n | awk '{v[NR]=$1} END {print v[int((NR+1)/2)]}')
  awk -v us="$median" '{printf "%.4f %.1f", us / 1e6, $1 / 1024}' "$out/$name.time"
}

printf '%8s | %-22s | %-22s | %-22s | %-22s | %s\n' poses "hexcal (default) s MiB" "hexcal (unweighted)" "Ceres 2.1" "scipy least_squares" "Ceres/hexcal, scipy/hexcal (time; memory)"
for n in "${sizes[@]}"; do
  "$hexcal" poses --robot "$out/actual.toml" --count "$n" --seed 2 --out "$out/poses-$n.csv" 2>/dev/null
  "$hexcal" simulate --robot "$out/actual.toml" --poses "$out/poses-$n.csv" --noise none \
    --method m1 --out "$out/data-$n.csv"
  h=$(run "hexcal-$n" "$out/hexcal-$n.log" "$hexcal" calibrate --robot "$out/nominal.toml" \
    --data "$out/data-$n.csv" --method m1 --out "$out/hexcal-$n.toml" --report "$out/hexcal-$n.json")
  u=$(run "hexcal-none-$n" "$out/hexcal-none-$n.log" "$hexcal" calibrate --robot "$out/nominal.toml" \
    --data "$out/data-$n.csv" --method m1 --weights none --out "$out/hexcal-none-$n.toml" \
    --report "$out/hexcal-none-$n.json")
  c=$(run "ceres-$n" "$out/ceres-$n.log" "$out/ceres-m1" "$out/nominal.toml" "$out/data-$n.csv" 2)
  s=$(run "scipy-$n" "$out/scipy-$n.log" python3 "$root/benches/peers/scipy/m1.py" \
    "$out/nominal.toml" "$out/data-$n.csv")
  # Same parameters: the peers' against hexcal's, within 1e-6 (mm, deg).
  python3 - "$out/hexcal-none-$n.json" "$out/ceres-$n.out" "$out/scipy-$n.out" <<'PY'
import json, sys
hx = {p["name"]: p["value"] for p in json.load(open(sys.argv[1]))["parameters"]}
for path in sys.argv[2:]:
    peer = dict((ln.split(",")[0], float(ln.split(",")[1])) for ln in open(path))
    worst, name = max((abs(v - hx[k]), k) for k, v in peer.items())
    if not worst <= 1e-6:
        sys.exit(f"{path}: {name} differs from hexcal's by {worst}")
PY
  ratio=$(echo "$u $c $s" | awk '{printf "%.1fx, %.0fx; %.1fx, %.1fx", $3/$1, $5/$1, $4/$2, $6/$2}')
  printf '%8s | %-22s | %-22s | %-22s | %-22s | %s\n' "$n" "$h" "$u" "$c" "$s" "$ratio"
done
echo "parameters of Ceres and scipy within 1e-6 (mm, deg) of hexcal's at every size; files in $out"
