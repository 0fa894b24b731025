#!/usr/bin/env bash
# The main job on its built-in default: builds everything (simulator, SS-411 firmware
# images, host reference), then runs the firmware on the simulated SS-411 board over a
# default sweep of sun directions and prints what a lab bench would show:
#   - per-function and per-stage clocks and milliseconds at 49 MHz, per measurement;
#   - RAM high-water marks (IRAM by region, stack depth and path, XRAM by symbol), flash;
#   - the decoded SUN_VECTOR packets with their errors against the truth;
#   - the paper's Table 3 side by side: assembly (correctly rounded, faithful), project C
#     and SDCC library float multiply;
#   - the duty cycle and supply current with PCON idle between measurements (MODE 0),
#     and simulated frames per host second against the spinning build;
#   - the host reference (double) on the same ADC images.
# Options: scripts/main.sh [FRAMES_FILE] (default: 48 directions, generated).
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh >/dev/null
ISS=build/iss8051/iss8051
ASM=build/firmware/asm/ss411_asm.ihx
C=build/firmware/c/ss411_c.ihx
PERIOD=0.15
FRAMES=${1:-build/main_sweep.frames}
if [[ $# -eq 0 ]]; then
  # 40 directions uniform in solid angle over the 70 deg cone, 2 of each overlap type
  $ISS frames generate --random 40 --overlap 2 --seed 2026 --out "$FRAMES" >/dev/null
fi
N=$(grep -c '^frame ' "$FRAMES")
CYCLES=$(python3 -c "print(int(49e6 * $PERIOD * ($N + 0.05)))")

echo "== SS-411 firmware ($ASM) on the simulated board: $N sun directions, one SYNC per $PERIOD s frame =="
set +e
$ISS run "$ASM" --frames "$FRAMES" --frame-period $PERIOD --max-cycles "$CYCLES" --profile \
  --packet-rows "$N" --dump-images build/main-images.txt --report build/main-report.json \
  --coverage build/main-coverage.info --junit build/main-junit.xml
rc=$?
set -e
[[ $rc -eq 0 || $rc -eq 3 ]] || { echo "main: the run failed with status $rc"; exit $rc; }

python3 - build/main-report.json <<'PY'
import json, sys
r = json.load(open(sys.argv[1]))
st = {s["name"]: s for s in r["stages"]["stages"]}
print("\n== Against the paper's figures (49 MHz) ==")
seg, it = st["segmentation"]["ms"], st["nlsq_iteration"]["ms"]
print(f"segmentation     mean {seg['mean']:.2f} ms, max {seg['max']:.2f} ms   (paper: < 5 ms; target 1.0 ms, "
      f"the dark level is computed during the readout)")
print(f"NLSQ iteration   mean {it['mean']:.2f} ms, max {it['max']:.2f} ms   (paper: 15.4 ms; target 6.0 / 7.0 ms)")
fixed = sum(st[k]["ms"]["mean"] for k in ("acquisition", "segmentation", "assignment", "optics"))
full = fixed + 10 * it["max"]
print(f"measurement with 10 iterations: {full:.1f} ms -> {1000 / full:.1f} Hz   (paper: about 5 Hz; target 80 ms)")
for f in r["functions"]["functions"]:
    if f["name"] == "__fsmul":
        print(f"float multiply (asm): {f['calls']} calls, mean {f['mean']:.1f} clocks   (paper: 175 by hand, 270 in C)")
sv = r["sun_vectors"]
e = sv.get("error_deg", {})
print(f"sun vectors: {sv['valid']} valid of {sv['replies']}; error vs truth mean {e.get('mean', float('nan')):.4f} deg, "
      f"solid-angle weighted {e.get('solid_angle_weighted_mean', float('nan')):.4f} deg   (paper: 0.16 lab, 0.05 simulated)")
# the ADC images behind the reported sun vectors, for the host reference below
reported = {p["fields"]["frame"] for p in r["packets"] if "error_deg" in p}
with open("build/main-images.txt") as src, open("build/main-images-reported.txt", "w") as dst:
    for line in src:
        if not line.startswith("image ") or int(line.split()[1]) in reported:
            dst.write(line)
ram = r["ram"]["iram"]
print(f"RAM: IRAM {ram['written_bytes']} B written, max SP 0x{ram['max_sp']:02X} (headroom {ram['headroom']} B; target 32); "
      f"XRAM {r['ram']['xram']['written_bytes']} B (target 1536); flash {r['flash']['used_bytes']} B of {r['flash']['limit']}")
PY

echo
echo "== Off-line reference (host, double) on the ADC images behind those sun vectors =="
build/firmware/host/ss411_ref --images build/main-images-reported.txt | tail -2

echo
echo "== The paper's Table 3 side by side: assembly (correctly rounded and faithful), project C and SDCC library float multiply =="
LIB=build/firmware/lib/ss411_lib.ihx
set +e
for v in c lib faithful; do
  img=build/firmware/$v/ss411_$v.ihx
  $ISS run "$img" --frames "$FRAMES" --frame-period $PERIOD --max-cycles "$CYCLES" --profile --quiet \
    --packet-rows 0 --report build/main-report-$v.json >/dev/null 2>&1
  rc=$?
  [[ $rc -eq 0 || $rc -eq 3 ]] || { echo "main: the $v image failed with status $rc"; exit $rc; }
done
set -e
build/bench/fsmul_bench --pairs 20000 | sed -n '4,10p'
python3 - build/main-report.json build/main-report-c.json build/main-report-lib.json build/main-report-faithful.json <<'PY'
import json, sys
reps = [json.load(open(f)) for f in sys.argv[1:]]
def fn(rep, name):
    return next((f for f in rep["functions"]["functions"] if f["name"] == name), None)
def st(rep, name):
    return next(s for s in rep["stages"]["stages"] if s["name"] == name)
names = ["asm/fsmul.asm", "firmware/float/fsmul.c", "SDCC 4.2 library", "asm/fsmulf.asm (faithful)"]
mul = [fn(r, "__fsmul")["mean"] for r in reps]
calls = [fn(r, "__fsmul")["calls"] / st(r, "measurement")["count"] for r in reps]
meas = [st(r, "measurement")["ms"]["mean"] for r in reps]
it = [st(r, "nlsq_iteration")["ms"]["mean"] for r in reps]
print(f"\nin situ, {reps[0]['sun_vectors']['replies']} frames (per call: __fsmul's mean; per measurement: the measurement stage's mean)")
print(f"{'multiply':24} {'clocks/call':>11} {'calls/meas.':>11} {'meas. ms':>9} {'iter. ms':>9}")
for n, m, c, ms, i in zip(names, mul, calls, meas, it):
    print(f"{n:24} {m:11.1f} {c:11.0f} {ms:9.2f} {i:9.2f}")
print("\nTable 3 (paper: C library 270, hand-optimised 175 clocks; multiply 35 %, overall 12 % faster):")
print(f"{'C routine':24} {'C clocks':>9} {'asm routine':26} {'asm clocks':>10} {'multiply speed-up':>18} "
      f"{'overall speed-up':>17}")
for k in (2, 1):
    for a in (0, 3):
        print(f"{names[k]:24} {mul[k]:9.0f} {names[a]:26} {mul[a]:10.0f} {100 * (mul[k] - mul[a]) / mul[k]:17.0f} % "
              f"{100 * (meas[k] - meas[a]) / meas[k]:15.0f} %")
sv = [r["sun_vectors"] for r in reps]
print(f"(sun vectors, mean error vs truth: " + ", ".join(
    f"{n} {s.get('error_deg', {}).get('mean', float('nan')):.4f} deg" for n, s in zip(names, sv)) + ")")
PY

echo
echo "== Idle between measurements (MODE 0: one measurement per SYNC, one SYNC per frame) =="
# C8051F41x data sheet Rev. 1.1, Table 3.1 (p. 37-38), VDD = 2.5 V, typical: 13.5 mA CPU
# active and 7.5 mA idle at 50 MHz, less 0.20 / 0.13 mA per MHz below: 13.3 / 7.37 mA at
# 49 MHz (digital core only; the ADC, reference and detector come on top).
printf 'at 0 APP_COMMAND id=2 mode=0\nper-frame SYNC\nper-frame offset %sms SUN_VECTOR\n' \
  "$(python3 -c "print(round(($PERIOD - 0.012) * 1e3, 3))")" > build/main-sync.nsp
set +e
for v in asm spin; do
  img=build/firmware/$v/ss411_$v.ihx
  $ISS run "$img" --frames "$FRAMES" --frame-period $PERIOD --max-cycles "$CYCLES" --profile --quiet \
    --nsp-script build/main-sync.nsp --packet-rows 0 --report build/main-sync-$v.json >/dev/null 2>&1
  rc=$?
  # 5: halted in idle after the last frame's reply (nothing left to wake the core)
  [[ $rc -eq 0 || $rc -eq 3 || $rc -eq 5 ]] || { echo "main: the $v image failed with status $rc"; exit $rc; }
done
set -e
python3 - build/main-sync-asm.json build/main-sync-spin.json "$N" "$PERIOD" <<'PY'
import json, sys
n, period = int(sys.argv[3]), float(sys.argv[4])
ACTIVE_MA, IDLE_MA = 13.5 - 0.20, 7.5 - 0.13
for f, what in ((sys.argv[2], "spinning (before)"), (sys.argv[1], "PCON idle (after)")):
    r = json.load(open(f))
    st = {s["name"]: s for s in r["stages"]["stages"]}
    frames_cycles = n * period * r["sysclk_hz"]
    # busy: the measurements, the NSP replies (packet stage) and the UART interrupts
    busy = st["measurement"]["cycles"]["total"] + st["packet"]["cycles"]["total"] \
        + r["functions"]["isr"]["total"]
    idle = "idle" in what
    duty = busy / frames_cycles if idle else 1.0
    ma = duty * ACTIVE_MA + (1 - duty) * IDLE_MA
    print(f"{what:18}: {r['sun_vectors']['valid']} of {r['sun_vectors']['replies']} fixes; CPU busy "
          f"{100 * busy / frames_cycles:.1f} % of each {period * 1e3:.0f} ms frame (measurement and replies), "
          f"{'idle' if idle else 'spinning'} otherwise -> {100 * duty:.1f} % active, {ma:.2f} mA average; "
          f"{n / r['host_seconds']:.1f} simulated frames per host second")
print(f"(core supply, data sheet Table 3.1 at VDD = 2.5 V: {ACTIVE_MA:.2f} mA active, {IDLE_MA:.2f} mA idle at 49 MHz)")
PY
echo
echo "== Firmware coverage (lcov; branches: both directions of every conditional jump) =="
REG=traces/regression_800.frames
if [[ "${COVERAGE_REGRESSION:-1}" != 0 ]]; then
  RN=$(grep -c '^frame ' "$REG")
  set +e
  $ISS run "$ASM" --frames "$REG" --frame-period $PERIOD --max-cycles "$(python3 -c "print(int(49e6 * $PERIOD * ($RN + 0.05)))")" \
    --quiet --packet-rows 0 --coverage build/regression-coverage.info --report build/regression-report.json
  set -e
fi
python3 - build/main-report.json build/regression-report.json <<'PY'
import json, os, sys
for path, what in zip(sys.argv[1:], ("main sweep", "regression set (800 frames)")):
    if not os.path.exists(path):
        continue
    cov = json.load(open(path)).get("coverage")
    if not cov:
        continue
    t = cov["total"]
    print(f"{what}: lines {t['lines_hit']}/{t['lines']} ({t['line_percent']:.1f} %), branches {t['branches_hit']}/"
          f"{t['branches']} ({t['branch_percent']:.1f} %), functions {t['functions_hit']}/{t['functions']}")
    for f in cov["files"]:
        print(f"  {f['file']:<16} lines {f['lines_hit']:4}/{f['lines']:<4} ({f['line_percent']:5.1f} %)  branches "
              f"{f['branches_hit']:4}/{f['branches']:<4} ({f['branch_percent']:5.1f} %)")
PY
if command -v genhtml >/dev/null; then
  genhtml --quiet --branch-coverage -o build/coverage-html build/main-coverage.info \
    $( [[ -f build/regression-coverage.info ]] && echo build/regression-coverage.info ) >/dev/null 2>&1 \
    && echo "HTML: build/coverage-html/index.html (main sweep + regression set)"
fi

echo
echo "== Figures (SVG) =="
/usr/bin/python3 scripts/plot_report.py build/main-report.json build/main || true

echo
echo "reports: build/main-report.json (asm), build/main-report-{c,lib,faithful}.json, build/main-sync-{asm,spin}.json; ADC images: build/main-images.txt"
echo "JUnit: build/main-junit.xml, coverage: build/main-coverage.info"
exit 0
