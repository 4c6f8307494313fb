#!/usr/bin/env bash
# The Jugglebot Stewart platform, real data: build its robot file from the
# design values with `hexcal new-robot`, calibrate M-I with free leg gains
# on the 108-pose session, and validate on the 60-pose held-out session
# (target frames re-identified: the motion-capture frames moved between
# the sessions). Usage: run.sh [OUT_DIR]; HEXCAL names the binary (default:
# `hexcal` on the PATH, else this repository's release build).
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

# Design values (upstream's optimize_robot_geometry.py): joints on circles
# of radius 410 mm (base) and 219.075 mm (platform), pairs centred at 210,
# 330 and 90 deg, half-angles 10 deg (base) and 55.6987777 deg (platform),
# home height 565 mm; leg sensors count motor revolutions (gains in mm per
# revolution: the inverse of the owner's 13.21144e-3 .. 14.03256e-3 rev/mm);
# a zero reading is the home leg length. The stroke is not among the design
# values: [640, 1000] mm covers the readings of both sessions.
"$HEXCAL" new-robot --name "Jugglebot (design values)" \
  --base-radius 410 --platform-radius 219.075 \
  --first-pair 210 --base-half-angle 10 --platform-half-angle 55.6987777 \
  --home-height 565 --stroke 640 1000 \
  --x -50 50 --y -50 50 --z 0 250 \
  --gain 75.69212 71.19667 72.34184 70.80093 70.62112 71.26226 --zero home \
  --out "$out/jugglebot.toml"
# The leg offsets are where the motors were homed, known to a few
# centimetres rather than the default 1 mm: their moves are notes of the
# calibration, not failed gates.

# The upstream files name their columns leg_length_1..6, position_x..z,
# orientation_x..w: give them hexcal's names (quaternion w last).
expected='leg_length_1,leg_length_2,leg_length_3,leg_length_4,leg_length_5,leg_length_6,position_x,position_y,position_z,orientation_x,orientation_y,orientation_z,orientation_w'
for f in calibration_108 heldout_60; do
  header="$(head -n 1 "$here/$f.csv" | tr -d '\r')"
  if [ "$header" != "$expected" ]; then
    echo "run.sh: $f.csv: unexpected header: $header" >&2
    exit 2
  fi
  { echo "L1,L2,L3,L4,L5,L6,x,y,z,qx,qy,qz,qw"; tail -n +2 "$here/$f.csv"; } > "$out/$f.csv"
done

"$HEXCAL" calibrate --robot "$out/jugglebot.toml" --data "$out/calibration_108.csv" \
  --method m1 --free 'gain*' --device mocap \
  --out "$out/calibrated.toml" --report "$out/calibration.json" --html "$out/calibration.html" \
  > "$out/calibration.txt"
"$HEXCAL" validate --robot "$out/jugglebot.toml" --calibrated "$out/calibrated.toml" \
  --data "$out/heldout_60.csv" --reidentify-targets --device mocap \
  --report "$out/validation.json" --html "$out/validation.html" > "$out/validation.txt"

grep -E '^solver|^rank' "$out/calibration.txt"
# The leg RMS lines: carried over first, re-identified second.
rms="$(grep 'leg-length residual RMS' "$out/validation.txt")"
echo "$rms"
carried="$(echo "$rms" | sed -n 1p | awk '{print $(NF-2)}')"
reidentified="$(echo "$rms" | sed -n 2p | awk '{print $(NF-2)}')"
echo "held-out leg RMS after calibration: ${carried} mm with the target frames carried over, ${reidentified} mm re-identified"
# Predicted against measured: the calibration's covariance propagated to
# the held-out poses (forward kinematics of the calibrated robot from their
# leg readings), the measured target in the device's frame, with the legs'
# own noise at use time (the noise model's 0.004 revolutions).
"$HEXCAL" fk --robot "$out/calibrated.toml" --data "$out/heldout_60.csv" \
  --out "$out/heldout-poses.csv" --quiet
"$HEXCAL" predict --robot "$out/calibrated.toml" --calibration "$out/calibration.json" \
  --at "$out/heldout-poses.csv" --frame target --report "$out/prediction.json" > /dev/null
command -v python3 >/dev/null || { echo "run.sh: reading prediction.json needs python3" >&2; exit 2; }
predicted="$(python3 - "$out/prediction.json" <<'PY'
import json, math, sys
points = json.load(open(sys.argv[1]))["with_sensor_noise"]["points"]
rms = lambda k: math.sqrt(sum(p[k] ** 2 for p in points) / len(points))
print(f"{rms('position_mm'):.4f} {rms('leg_rms_mm'):.4f}")
PY
)"
read -r pred_pos pred_leg <<<"$predicted"
meas_pos="$(grep 'position norm' "$out/validation.txt" | sed -n 2p | awk '{print $(NF-2)}')"
echo "predicted (covariance and leg noise): position RMS ${pred_pos} mm, leg RMS ${pred_leg} mm"
echo "measured (validate, target frames re-identified): position RMS ${meas_pos} mm, leg RMS ${reidentified} mm"
awk -v p="$pred_leg" -v m="$reidentified" 'BEGIN {
  r = m * m - p * p
  printf "beyond the prediction (the mocap noise and unmodelled error): %.4f mm RMS per leg\n", (r > 0 ? sqrt(r) : 0)
}'
# The measured figure holds what the prediction does plus the motion
# capture's noise and any unmodelled error: it cannot be the smaller.
awk -v p="$pred_leg" -v m="$reidentified" 'BEGIN { exit !(p <= m) }' || {
  echo "run.sh: the predicted leg RMS ${pred_leg} mm exceeds the measured ${reidentified} mm" >&2
  exit 1
}
awk -v r="$reidentified" 'BEGIN { exit !(r < 0.35) }' || {
  echo "run.sh: the held-out leg RMS with re-identified targets is ${reidentified} mm, not below 0.35 mm" >&2
  exit 1
}
