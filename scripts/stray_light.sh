#!/bin/sh
# Stray light, the full sets (issue 12 item 6): 240 frames with a glint of half the sun's
# brightness and 240 with Earth albedo 0.3, each through the firmware on the simulator and
# the host reference with the firmware's assignment (ss_assign_stray) and with the paper's
# alone; prints the table per seed (tests/firmware/stray_light.py; ctest runs the first 120
# frames of seed 2026).
# Asserts the issue's target on every seed given: glint at least 95 % valid and no firmware
# fix more than 1 deg off; albedo every frame within 1 deg. Seed 2026 (the default) and 11
# meet it; seed 7 has two glint fits 1.5-2 deg off (firmware/README.md, "Stray light").
# Usage:
#   scripts/stray_light.sh [build-dir] [seed ...]
set -eu
here=$(cd "$(dirname "$0")/.." && pwd)
build=${1:-$here/build}
[ $# -gt 0 ] && shift
seeds=${*:-2026}
tools="--iss $build/iss8051/iss8051 --ref $build/firmware/host/ss411_ref --image $build/firmware/asm/ss411_asm.ihx"
status=0
for seed in $seeds; do
    python3 "$here/tests/firmware/stray_light.py" $tools --frames 240 --seed "$seed" --glint 0.5 --agreement-deg 0.001 \
        --min-valid-stray 0.95 --max-wrong-stray 0 || status=1
    python3 "$here/tests/firmware/stray_light.py" $tools --frames 240 --seed "$seed" --albedo 0.3 --agreement-deg 0.001 \
        --min-valid-all 1.0 --max-error-all 1.0 || status=1
done
exit $status
