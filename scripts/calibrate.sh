#!/usr/bin/env bash
# The SS-411 calibration campaign on the simulated test rig (docs/CALIBRATION.md, the
# paper's "Laboratory testing"): builds everything, then
#   1. writes the built-in rig (a misaligned two-axis platform, eq. 23) and two joint
#      sequences (400 calibration, 100 validation points uniform in solid angle),
#      renders their frames for a unit drawn at 1 sigma from the assembly tolerances;
#   2. runs the firmware (build/firmware/asm/ss411_asm.ihx) on the simulated board over
#      the calibration frames (noisy detector, seam on) and fits the twelve parameters;
#   3. uploads the fitted sensor constants (APP_COMMAND SENSOR), saves them to flash
#      (SAVE_CONFIG) and restarts from the flashed image;
#   4. runs the validation sequence, compares on-line with the off-line reference;
#   5. prints the table and draws the residual map (build/cal/residual_map.svg).
#   (between 2 and 3: the unit's line shape fitted from the calibration images, the
#   geometry refitted with it; both uploaded)
# Options are those of `ss411_cal campaign` (e.g. --calibration 200 --seed 7 --perturb 2,
# --calibration-frames F --validation-frames G for frames made elsewhere, --no-shape for
# the nominal peak model). A unit with 1.3 px lines instead of 3.0 px:
#   scripts/calibrate.sh --slit-width 52 --work build/cal-narrow
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh >/dev/null
[[ -x build/calib/ss411_cal ]] || { echo "calibrate: ss411_cal was not built (needs libeigen3-dev)"; exit 1; }
WORK=build/cal
WORK_ARG=(--work "$WORK")
for ((i = 1; i <= $#; i++)); do [[ "${!i}" == "--work" ]] && { j=$((i + 1)); WORK=${!j}; WORK_ARG=(); }; done
set +e
build/calib/ss411_cal campaign "${WORK_ARG[@]}" "$@"
rc=$?
set -e
# matplotlib comes from Debian (python3-matplotlib): the system Python has it even when
# another python3 is first on the PATH.
PY=python3
$PY -c "import matplotlib" 2>/dev/null || PY=/usr/bin/python3
$PY scripts/plot_calibration.py "$WORK" || echo "calibrate: no residual map (python3-matplotlib missing)"
exit $rc
