#!/usr/bin/env bash
# Every output a refactoring must leave unchanged, into one folder: the
# demo's stdout and files, calibrations by every built-in method and by
# method files (points, locked joints, the general route), observe, plan,
# ik, fk (from home, tracking, with encoders) on 100,000 rows, validate
# and export. Compare two builds with `diff -r`:
#
#   scripts/outputs.sh target/release/hexcal /tmp/before
#   ... change the code, rebuild ...
#   scripts/outputs.sh target/release/hexcal /tmp/after && diff -r /tmp/before /tmp/after
#
# Usage: scripts/outputs.sh HEXCAL OUT_DIR
set -euo pipefail
hexcal=$(realpath "$1")
out=$2
rm -rf "$out" && mkdir -p "$out" && cd "$out"
run() { # name, then the command's arguments; stdout, stderr and status kept
  local name=$1; shift
  set +e
  "$hexcal" "$@" >"$name.out" 2>"$name.err"
  echo $? >"$name.rc"
  set -e
}
run demo demo --out demo --quiet
run example example-robot --out n.toml
run perturb perturb --robot n.toml --seed 5 --out a.toml
run poses poses --robot a.toml --count 40 --seed 6 --out p.csv
for m in m1 m2 m2-distance m3; do
  run "sim-$m" simulate --robot a.toml --poses p.csv --seed 7 --method "$m" --out "d-$m.csv"
  run "cal-$m" calibrate --robot n.toml --data "d-$m.csv" --method "$m" \
    --out "c-$m.toml" --report "c-$m.json" --html "c-$m.html"
  run "obs-$m" observe --robot n.toml --data "d-$m.csv" --method "$m" --report "o-$m.json"
done
run cal-general calibrate --robot n.toml --data d-m3.csv --method m3 --route general \
  --out c-general.toml --report c-general.json
run cal-reject calibrate --robot n.toml --data d-m1.csv --method m1 --reject 3 \
  --restarts 2 --seed 4 --out c-reject.toml --report c-reject.json
# A laser tracker on three target points.
cat >points.toml <<'EOF'
format = "hexcal-method/1"
name = "tracker, three points"
[device]
kind = "points"
[joints]
q1 = "free"
q2 = "free"
q3 = "measured"
EOF
awk '/^\[target\]/{print; print "points = [[100.0, 0.0, 20.0], [-50.0, 86.6, 25.0], [-50.0, -86.6, 30.0]]"; next} {print}' n.toml >np.toml
run perturb-p perturb --robot np.toml --seed 8 --out ap.toml
run sim-points simulate --robot ap.toml --poses p.csv --seed 9 --method points.toml --out d-points.csv
run cal-points calibrate --robot np.toml --data d-points.csv --method points.toml \
  --device laser-tracker --out c-points.toml --report c-points.json
run obs-drawn observe --robot np.toml --method points.toml --report o-drawn.json
run plan-m1 plan --robot n.toml --method m1 --count 16 --candidates 2000 --seed 3 --out plan-m1.csv
run plan-m3 plan --robot n.toml --method m3 --count 12 --candidates 2000 --seed 3 --out plan-m3.csv
run ik ik --robot a.toml --poses p.csv --out ik.csv
run fk fk --robot a.toml --data d-m1.csv --out fk.csv
run fk-track fk --robot a.toml --data d-m1.csv --track --out fk-track.csv
run fk-enc fk --robot a.toml --data d-m3.csv --encoders --out fk-enc.csv
run poses-big poses --robot a.toml --count 100000 --seed 10 --out big.csv
run sim-big simulate --robot a.toml --poses big.csv --seed 11 --method m1 --out d-big.csv
run fk-big fk --robot a.toml --data d-big.csv --out fk-big.csv
run validate validate --robot n.toml --calibrated c-m1.toml --data d-m1.csv \
  --report v.json --html v.html
run export-json export --robot c-m1.toml --format json --out e.json
run export-cnc export --robot c-m1.toml --format linuxcnc --machine-units mm --out e.hal --force
rm -f big.csv d-big.csv
# Times on stderr vary from run to run.
sed -i -E 's/\[ *[0-9.]+ s\]/[time]/g; s/in [0-9.]+ (m?s)\b/in (time)/g' ./*.err
