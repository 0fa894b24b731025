#!/usr/bin/env python3
"""ss411_ref on frames that give no fix (the first frames of the regression set, made
black): it says there is nothing to compare, and its JSON holds a count of 0 and no
error figures, rather than a mean error of 0.

usage: ss411_ref_nofix_test.py SS411_REF REGRESSION.frames"""
import json
import os
import subprocess
import sys
import tempfile


def main():
    ref, frames = sys.argv[1:3]
    head, k = [], 0
    for line in open(frames):
        if line.startswith("@frames "):
            line = "@frames 3\n"
        if line.startswith("frame "):
            if k == 3:
                break
            k += 1
            meta, _ = line.split(" : ", 1)
            line = meta + " : " + " ".join(["0"] * 256) + "\n"
        head.append(line)
    with tempfile.TemporaryDirectory() as d:
        f = os.path.join(d, "black.frames")
        open(f, "w").writelines(head)
        j = os.path.join(d, "out.json")
        r = subprocess.run([ref, "--frames", f, "--json", j], capture_output=True, text=True)
        print(r.stdout, r.stderr)
        stats = json.load(open(j))["stats"] if os.path.exists(j) else None
    ok = (r.returncode == 0 and "3 images, 0 fixes" in r.stdout and
          "error vs truth: no fix with a truth to compare against" in r.stdout and "mean 0.0000" not in r.stdout and
          stats == {"count": 0})
    print("ok" if ok else f"FAIL (status {r.returncode}, stats {stats})")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
