#!/usr/bin/env python3
"""Every SS-411 firmware image (the asm, C and SDCC-library multiplies, and the spinning
build without PCA0 idle) runs the first 20 frames of the regression set on the board
without a single reset (a watchdog period shorter than the slowest image's longest
main-loop pass resets it in a loop) and answers every SUN_VECTOR request with a valid
fix within 0.5 deg of the truth.

usage: variants_test.py ISS8051 FIRMWARE_BUILD_DIR REGRESSION.frames"""
import json
import os
import subprocess
import sys
import tempfile

VARIANTS = ["asm", "c", "lib", "spin"]


def main():
    iss, fwdir, frames = sys.argv[1:4]
    failures = []
    with tempfile.TemporaryDirectory() as d:
        for v in VARIANTS:
            img = os.path.join(fwdir, v, f"ss411_{v}.ihx")
            rep = os.path.join(d, f"{v}.json")
            # 20 frames at 0.15 s: 147M cycles at 49 MHz (status 3: the cycle limit)
            r = subprocess.run([iss, "run", img, "--frames", frames, "--frame-period", "0.15", "--max-cycles",
                                "147000000", "--quiet", "--packet-rows", "0", "--report", rep],
                               capture_output=True, text=True)
            rp = json.load(open(rep)) if os.path.exists(rep) else {}
            sv = rp.get("sun_vectors", {})
            ok = (r.returncode == 3 and rp.get("resets_total") == 0 and sv.get("replies", 0) >= 18 and
                  sv.get("valid") == sv.get("replies") and sv.get("error_deg", {}).get("max", 99) < 0.5)
            print(f"{'ok  ' if ok else 'FAIL'} {v}: status {r.returncode}, resets {rp.get('resets_by_cause')}, "
                  f"{sv.get('valid')} valid of {sv.get('replies')} replies, max error {sv.get('error_deg', {}).get('max')}")
            if not ok:
                failures.append(v)
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
