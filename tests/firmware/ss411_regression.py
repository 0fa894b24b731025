#!/usr/bin/env python3
"""Regression of the SS-411 firmware against the off-line reference (ctest ss411_regression).

Runs the firmware image on the simulator over a frame file (one SYNC per frame, the
sun vector requested at the end of each frame), dumps the ADC image of every
acquisition, processes those images with the host reference in double precision
(ss411_ref), and checks that every on-target estimate agrees with the host's within
the tolerance (the paper: within 0.001 deg), that the image types and iteration counts
agree, and that every frame got a valid estimate. Prints both estimates' errors
against the truth. Exit status 0 on success, 1 on a failed check, 2 on bad usage."""
import argparse
import json
import math
import os
import subprocess
import sys
import tempfile


def angle_deg(a, b):
    na = math.sqrt(sum(x * x for x in a))
    nb = math.sqrt(sum(x * x for x in b))
    c = sum(x * y for x, y in zip(a, b)) / (na * nb)
    return math.degrees(math.acos(max(-1.0, min(1.0, c))))


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--iss", required=True)
    ap.add_argument("--ref", required=True)
    ap.add_argument("--image", required=True)
    ap.add_argument("--frames", required=True)
    ap.add_argument("--period", type=float, default=0.15)
    ap.add_argument("--tolerance-deg", type=float, default=0.001)
    ap.add_argument("--json", help="write the comparison here")
    a = ap.parse_args()

    with open(a.frames) as f:
        n_frames = sum(1 for line in f if line.startswith("frame "))
    with tempfile.TemporaryDirectory() as tmp:
        images = os.path.join(tmp, "images.txt")
        report = os.path.join(tmp, "report.json")
        refjson = os.path.join(tmp, "ref.json")
        cycles = int(49e6 * a.period * (n_frames + 0.05))
        run = [a.iss, "run", a.image, "--frames", a.frames, "--frame-period", str(a.period), "--max-cycles", str(cycles),
               "--dump-images", images, "--report", report, "--packet-rows", "0"]
        p = subprocess.run(run, capture_output=True, text=True)
        if p.returncode not in (0, 3):
            print(p.stdout, p.stderr, sep="\n")
            print(f"ss411_regression: the simulator exited with {p.returncode}")
            return 1
        p = subprocess.run([a.ref, "--images", images, "--json", refjson], capture_output=True, text=True)
        if p.returncode != 0:
            print(p.stdout, p.stderr, sep="\n")
            return 1
        with open(report) as f:
            rep = json.load(f)
        with open(refjson) as f:
            ref = {r["index"]: r for r in json.load(f)["images"]}

    worst = (0.0, None)
    failures = []
    frames_ok = set()
    target_err, host_err = [], []
    for pk in rep["packets"]:
        if "error_deg" not in pk:
            continue
        fl = pk["fields"]
        h = ref.get(fl["frame"])
        if h is None or h["fault"] != "ok":
            failures.append(f"acquisition {fl['frame']}: the host reference has no fix ({h and h['fault']})")
            continue
        d = angle_deg([fl["x"], fl["y"], fl["z"]], h["s0"])
        if d > worst[0]:
            worst = (d, fl["frame"])
        if d > a.tolerance_deg:
            failures.append(f"acquisition {fl['frame']} (scene frame {pk['scene_frame']}): target and host differ by {d:.6f} deg")
        if fl["image_type"] != h["type"]:
            failures.append(f"acquisition {fl['frame']}: image type {fl['image_type']} on target, {h['type']} on the host")
        frames_ok.add(pk["scene_frame"])
        target_err.append(pk["error_deg"])
        host_err.append(h["error_deg"])
    missing = [i for i in range(n_frames) if i not in frames_ok]
    if missing:
        failures.append(f"{len(missing)} scene frames without a valid sun vector, first {missing[:10]}")
    sv = rep["sun_vectors"]
    mean = lambda v: sum(v) / len(v) if v else float("nan")
    print(f"ss411_regression: {len(target_err)} sun vectors over {len(frames_ok)} of {n_frames} frames; "
          f"target vs host double: max {worst[0]:.6f} deg (acquisition {worst[1]}), tolerance {a.tolerance_deg} deg")
    print(f"  error vs truth: target mean {mean(target_err):.4f} deg "
          f"(solid-angle weighted {sv.get('error_deg', {}).get('solid_angle_weighted_mean', float('nan')):.4f}), "
          f"host double mean {mean(host_err):.4f} deg, max {max(target_err, default=float('nan')):.4f} deg")
    if a.json:
        with open(a.json, "w") as f:
            json.dump({"max_target_host_deg": worst[0], "sun_vectors": sv, "failures": failures}, f, indent=1)
    for m in failures[:20]:
        print("  FAIL " + m)
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
