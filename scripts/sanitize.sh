#!/usr/bin/env bash
# The sanitizer configuration (CI): clang with ASan + UBSan (the `sanitize` preset, in
# build-asan, which scripts/fuzz.sh shares), the unit tests (the iss8051_tests executable)
# and the fuzz regressions under it, then a short firmware regression: the first N frames
# (default 40) of the 800-frame set against the host reference.
#   scripts/sanitize.sh [N]
set -euo pipefail
cd "$(dirname "$0")/.."
N=${1:-40}
B=build-asan
[ -f $B/build.ninja ] || cmake --preset sanitize >/dev/null
# Only what the run below needs (the simulator, the host reference, the firmware and the
# unit tests): the tools, benchmarks and campaign tests are built and run by the release
# configuration, and an ASan build of all of them would double CI's time.
cmake --build $B -j2 --target iss8051 ss411_ref ss411_firmware iss8051_tests
export ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1
$B/tests/iss8051_tests --gtest_brief=1
for c in $(python3 tests/fuzz-regressions/check.py --list); do
  python3 tests/fuzz-regressions/check.py --iss $B/iss8051/iss8051 --fw $B/firmware/asm/ss411_asm.ihx "$c" >/dev/null \
    || { echo "sanitize: fuzz regression $c failed under ASan/UBSan"; exit 1; }
done
short=$B/regression_${N}.frames
python3 - traces/regression_800.frames "$short" "$N" <<'PY'
import sys
src, dst, n = sys.argv[1], sys.argv[2], int(sys.argv[3])
out, k = [], 0
for line in open(src):
    if line.startswith("@frames "):
        line = f"@frames {n}\n"
    if line.startswith("frame "):
        if k == n:
            break
        k += 1
    out.append(line)
open(dst, "w").writelines(out)
PY
python3 tests/firmware/ss411_regression.py --iss $B/iss8051/iss8051 --ref $B/firmware/host/ss411_ref \
        --image $B/firmware/asm/ss411_asm.ihx --frames "$short"
