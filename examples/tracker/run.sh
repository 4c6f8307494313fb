#!/usr/bin/env bash
# A laser-tracker owner's campaign, end to end with hexcal's commands only:
# the design file with its reflectors, a method file and `observe`, `plan`,
# `join` of the controller's leg log and the tracker's long export (metres,
# ';' between fields, decimal commas), `calibrate` from the design file
# with the tracker's frame unknown, `validate` on held-out sightings (12
# poses visited twice), `export` for LinuxCNC. Usage: run.sh [OUT_DIR];
# HEXCAL names the binary (default: `hexcal` on the PATH, else this
# repository's release build).
#
# The exports were simulated from a perturbed design (seed 11) with the
# tracker 1.9 m away and turned 150 deg, at the poses `plan` chooses below
# (leg noise 4 um, tracker 15 um per coordinate), by the test
# `tracker::a_tracker_owners_campaign_needs_no_user_code`:
# HEXCAL_TRACKER_EXAMPLE=examples/tracker cargo test --release --test it tracker
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
out="${1:-$here/out}"
if [ -z "${HEXCAL:-}" ]; then
  if command -v hexcal >/dev/null 2>&1; then
    HEXCAL=hexcal
  else
    (cd "$here/../.." && cargo build --release --quiet)
    HEXCAL="$here/../../target/release/hexcal"
  fi
fi
mkdir -p "$out"

# 1. The design: base joints on a 155 mm radius, platform on 95 mm, home
# 520 mm, struts 430 to 690 mm, three reflectors (platform frame, mm).
"$HEXCAL" new-robot --name "tracker cell" --base-radius 155 --platform-radius 95 \
  --base-half-angle 10 --platform-half-angle 50 --home-height 520 --stroke 430 690 \
  --points "80,0,30; -40,69.3,25; -40,-69.3,40" --out "$out/design.toml"
# 2. The set-up (three reflectors, leg lengths measured) and what it identifies.
"$HEXCAL" method show "$here/tracker.toml"
"$HEXCAL" observe --robot "$out/design.toml" --method "$here/tracker.toml" | head -n 4
# 3. The 30 poses to measure.
"$HEXCAL" plan --robot "$out/design.toml" --method "$here/tracker.toml" --count 30 \
  --seed 1 --out "$out/plan.csv"
# 4-5. The controller's leg log and the tracker's sightings, joined.
for s in session held; do
  "$HEXCAL" join --legs "$here/$s-legs.csv" --points "$here/$s-points.csv" \
    --robot "$out/design.toml" --out "$out/$s.csv"
done
# 6. Calibrate from the design file; the tracker's frame is registered from the data.
"$HEXCAL" calibrate --robot "$out/design.toml" --data "$out/session.csv" \
  --method "$here/tracker.toml" --out "$out/calibrated.toml" \
  --report "$out/calibration.json" > "$out/calibration.txt"
grep -E '^weights|^solver|^rank|^verdict' "$out/calibration.txt"
# 7. Held-out sightings: each reflector predicted from the leg readings.
"$HEXCAL" validate --robot "$out/design.toml" --calibrated "$out/calibrated.toml" \
  --data "$out/held.csv" --method "$here/tracker.toml" \
  --report "$out/validation.json" > "$out/validation.txt"
grep -E 'all points|leg residual' "$out/validation.txt"
# 8. LinuxCNC: the HAL parameters and the INI fragment beside them.
"$HEXCAL" export --robot "$out/calibrated.toml" --format linuxcnc --machine-units mm \
  --out "$out/cell.hal"
test -s "$out/cell.ini"
echo "run.sh: every step exited 0; outputs in $out"
