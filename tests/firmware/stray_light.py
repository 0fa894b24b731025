#!/usr/bin/env python3
"""Stray light on the SS-411 chain: the firmware on the simulator and the host reference.

Generates a frame set with a glint and/or Earth albedo (`iss8051 frames generate
--random N --glint G --albedo A --seed S`), runs the firmware image over it (one SYNC per
frame, the sun vector requested at the end of each frame, every ADC image dumped), and
processes the image each reported measurement used with the host reference (ss411_ref,
double, the image's exposure from the dump) twice: with the firmware's assignment (the
stray-light rule, ss_assign_stray) and with the paper's alone (--paper-assignment, no fix
beyond four peaks). Prints one row per chain: frames, valid fixes, valid %, max error
against the truth over the valid fixes, and wrong fixes (valid status, more than
--wrong-deg from the truth), plus the faults. Checks (each optional): the firmware and
the host reference with its assignment agree within --agreement-deg on every common fix
and on validity; the firmware has at least --min-valid-stray of the frames valid and at
most --max-wrong-stray wrong fixes; --max-error-all bounds the error of every chain but
the paper's. --line-ratios prints, per sun line (A, B, C, D) and per pair, the 5-pixel
sum the firmware's assignment uses (ss_stray_peaks: the pixels within 2 of the line's
brightest, less the dark level) over E = K x exposure x cos x Fresnel at the TRUE
direction (K = --sun-q8 / 256), at the line positions of the host reference's fix (its
pair means +- half the spacing), over the frames the host fixes: the brightness the
stray-light rule sees, separated from the geometry. Exit 0 on success, 1 on a failed
check, 2 on bad usage or a tool failure."""
import argparse
import json
import math
import os
import re
import subprocess
import sys
import tempfile


def angle_deg(a, b):
    na = math.sqrt(sum(x * x for x in a))
    nb = math.sqrt(sum(x * x for x in b))
    if na == 0 or nb == 0:
        return float("nan")
    c = sum(x * y for x, y in zip(a, b)) / (na * nb)
    return math.degrees(math.acos(max(-1.0, min(1.0, c))))


def default_sun_q8():
    """SS_SUN_Q8_DEFAULT from firmware/algo/ss411.h (the firmware's default sun_q8)."""
    header = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "firmware", "algo", "ss411.h")
    with open(header) as f:
        for line in f:
            m = re.match(r"#define SS_SUN_Q8_DEFAULT (\d+)u?\b", line)
            if m:
                return int(m.group(1))
    raise ValueError(f"{header}: no SS_SUN_Q8_DEFAULT")


def run(cmd):
    p = subprocess.run(cmd, capture_output=True, text=True)
    return p


def read_images(path):
    """{acquisition: (exposure_us, sun or None, codes)} from an ADC image dump."""
    out = {}
    with open(path) as f:
        for line in f:
            if not line.startswith("image "):
                continue
            head, data = line.split(":", 1)
            fields = head.split()
            kv = dict(x.split("=", 1) for x in fields[2:])
            sun = [float(v) for v in kv["sun"].split(",")] if "sun" in kv else None
            out[int(fields[1])] = (int(kv["exposure_us"]), sun, [int(c) for c in data.split()])
    return out


def sensor_of(frames):
    """The @sensor header of a frame file as floats."""
    with open(frames) as f:
        for line in f:
            if line.startswith("@sensor "):
                return {k: float(v) for k, v in (x.split("=", 1) for x in line.split()[1:]) if "," not in v}
    raise ValueError(f"{frames}: no @sensor line")


def line_ratios(images, host, sensor, sun_q8, used):
    """Per line and pair: the 5-pixel sums over E at the true direction (see the docstring)."""
    n = sensor["n"]
    sx = 2 * sensor["d_x"] / (math.cos(sensor["psi"]) * sensor["pitch"])
    sy = 2 * sensor["d_y"] / (math.sin(sensor["psi"]) * sensor["pitch"])
    per = {k: [] for k in ("A", "B", "C", "D", "x pair", "y pair", "A-D, isolated")}
    for idx in used:
        h = host.get(idx)
        if idx not in images or h is None or h["fault"] != "ok" or images[idx][1] is None:
            continue
        exposure, sun, c = images[idx]
        z = sun[2] / math.sqrt(sum(v * v for v in sun))
        ct = math.sqrt(1 - (1 - z * z) / (n * n))
        rs, rp = (z - n * ct) / (z + n * ct), (n * z - ct) / (n * z + ct)
        e = sun_q8 / 256 * exposure * z * (1 - 0.5 * (rs * rs + rp * rp))
        bg = min(sum(c[8 * b:8 * b + 8]) // 8 for b in range(32))
        pos = [h["m_x"] - sx / 2, h["m_x"] + sx / 2, h["m_y"] - sy / 2, h["m_y"] + sy / 2]
        r = []
        for p in pos:
            k0 = min(255, max(0, int(round(p))))
            k = max(range(max(0, k0 - 1), min(255, k0 + 1) + 1), key=lambda i: c[i])
            r.append(sum(max(0, v - bg) for v in c[max(0, k - 2):min(255, k + 2) + 1]) / e)
        for j, name in enumerate("ABCD"):
            per[name].append(r[j])
            if all(abs(pos[j] - pos[i]) > 5 for i in range(4) if i != j):
                per["A-D, isolated"].append(r[j])
        per["x pair"].append(min(r[0], r[1]))
        per["y pair"].append(min(r[2], r[3]))
    print(f"  5-pixel sum / E at the true direction (sun_q8 {sun_q8}), host reference's fixes:")
    print(f"  {'line':16} {'n':>5} {'min':>6} {'5 %':>6} {'median':>7} {'95 %':>6} {'max':>6}")
    for name, v in per.items():
        if not v:
            continue
        v.sort()
        q = lambda f: v[min(len(v) - 1, int(f * len(v)))]
        print(f"  {name:16} {len(v):5} {v[0]:6.3f} {q(0.05):6.3f} {q(0.5):7.3f} {q(0.95):6.3f} {v[-1]:6.3f}")


def summarize(name, rows, wrong_deg):
    """rows: list of (valid, error_deg or None, fault name)."""
    n = len(rows)
    valid = [r for r in rows if r[0]]
    errs = [r[1] for r in valid if r[1] is not None]
    wrong = sum(1 for e in errs if e > wrong_deg)
    faults = {}
    for r in rows:
        if not r[0]:
            faults[r[2]] = faults.get(r[2], 0) + 1
    return {"chain": name, "frames": n, "valid": len(valid), "valid_pct": 100.0 * len(valid) / n if n else 0.0,
            "max_error_deg": max(errs) if errs else float("nan"), "wrong": wrong, "faults": faults}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--iss", required=True)
    ap.add_argument("--ref", required=True)
    ap.add_argument("--image", required=True)
    ap.add_argument("--frames", type=int, default=240)
    ap.add_argument("--seed", type=int, default=2026)
    ap.add_argument("--glint", type=float, default=0.0)
    ap.add_argument("--albedo", type=float, default=0.0)
    ap.add_argument("--period", type=float, default=0.15)
    ap.add_argument("--wrong-deg", type=float, default=1.0)
    ap.add_argument("--rms-max", type=float, default=400.0, help="the firmware's residual bound (main.c RMS_MAX), counts")
    ap.add_argument("--agreement-deg", type=float, help="firmware vs host reference (its assignment)")
    ap.add_argument("--min-valid-stray", type=float, help="fraction of frames the firmware must fix")
    ap.add_argument("--max-wrong-stray", type=int, help="wrong fixes allowed the firmware")
    ap.add_argument("--max-error-all", type=float, help="largest error of a valid fix, firmware and host reference, deg")
    ap.add_argument("--min-valid-all", type=float, help="fraction of frames the firmware and the host reference must fix")
    ap.add_argument("--line-ratios", action="store_true", help="print the sun lines' 5-pixel sums over E (the docstring)")
    ap.add_argument("--sun-q8", type=int, default=default_sun_q8(),
                    help="--line-ratios: K x 256 (the configuration's sun_q8; default SS_SUN_Q8_DEFAULT)")
    ap.add_argument("--json", help="write the table here")
    ap.add_argument("--keep", help="keep the frames, images, report and host results in this directory")
    a = ap.parse_args()
    if a.frames < 1 or (a.glint <= 0 and a.albedo <= 0):
        print("stray_light: give --frames >= 1 and --glint and/or --albedo", file=sys.stderr)
        return 2

    with tempfile.TemporaryDirectory() as tmpdir:
        tmp = a.keep or tmpdir
        if a.keep:
            os.makedirs(tmp, exist_ok=True)
        frames = os.path.join(tmp, "stray.frames")
        gen = [a.iss, "frames", "generate", "--random", str(a.frames), "--seed", str(a.seed), "--out", frames]
        if a.glint > 0:
            gen += ["--glint", str(a.glint)]
        if a.albedo > 0:
            gen += ["--albedo", str(a.albedo)]
        p = run(gen)
        if p.returncode != 0:
            print(p.stdout, p.stderr, sep="\n")
            return 2
        images = os.path.join(tmp, "images.txt")
        report = os.path.join(tmp, "report.json")
        cycles = int(49e6 * a.period * (a.frames + 0.05))
        p = run([a.iss, "run", a.image, "--frames", frames, "--frame-period", str(a.period), "--max-cycles", str(cycles),
                 "--dump-images", images, "--report", report, "--packet-rows", "0"])
        if p.returncode not in (0, 3):
            print(p.stdout, p.stderr, sep="\n")
            print(f"stray_light: the simulator exited with {p.returncode}")
            return 2
        refs = {}
        for name, extra in (("host", []), ("paper", ["--paper-assignment"])):
            out = os.path.join(tmp, f"{name}.json")
            p = run([a.ref, "--images", images, "--json", out] + extra)
            if p.returncode != 0:
                print(p.stdout, p.stderr, sep="\n")
                return 2
            with open(out) as f:
                refs[name] = {r["index"]: r for r in json.load(f)["images"]}
        with open(report) as f:
            rep = json.load(f)
        dumped = read_images(images) if a.line_ratios else {}
        sensor = sensor_of(frames) if a.line_ratios else {}

    replies = [pk for pk in rep["packets"]
               if pk.get("command") == "SUN_VECTOR" and pk.get("dir") == "from_chip" and pk.get("fields")]
    failures = []
    if len(replies) != a.frames:
        failures.append(f"{len(replies)} sun-vector replies for {a.frames} frames")
    fw_rows, host_rows, paper_rows = [], [], []
    worst_agree = 0.0
    residual_checks = 0
    for pk in replies:
        fl = pk["fields"]
        fw_valid = bool(fl["status"] & 1)
        fw_rows.append((fw_valid, pk.get("error_deg"), f"fault {fl['fault']}"))
        for name, rows in (("host", host_rows), ("paper", paper_rows)):
            h = refs[name].get(fl["frame"])
            if h is None:
                failures.append(f"acquisition {fl['frame']}: no image in the dump")
                rows.append((False, None, "missing"))
                continue
            rows.append((h["fault"] == "ok", h.get("error_deg"), h["fault"]))
        h = refs["host"].get(fl["frame"])
        if a.agreement_deg is not None and h is not None:
            # the firmware's residual check (main.c RMS_MAX) has no counterpart in the host
            # reference: a fit above it is fault 9 there, a fix here
            if not fw_valid and fl["fault"] == 9 and h["fault"] == "ok" and h["rms"] >= a.rms_max:
                residual_checks += 1
            elif fw_valid != (h["fault"] == "ok"):
                failures.append(f"acquisition {fl['frame']}: firmware valid={fw_valid}, host reference {h['fault']}")
            elif fw_valid:
                d = angle_deg([fl["x"], fl["y"], fl["z"]], h["s0"])
                worst_agree = max(worst_agree, d)
                if d > a.agreement_deg:
                    failures.append(f"acquisition {fl['frame']}: firmware and host reference differ by {d:.6f} deg")

    table = [summarize("firmware (simulator)", fw_rows, a.wrong_deg),
             summarize("host reference, firmware's assignment", host_rows, a.wrong_deg),
             summarize("host reference, paper's assignment", paper_rows, a.wrong_deg)]
    what = " ".join(x for x in (f"glint {a.glint}" if a.glint > 0 else "", f"albedo {a.albedo}" if a.albedo > 0 else "") if x)
    print(f"stray_light: {a.frames} frames, {what}, seed {a.seed} (wrong: valid and more than {a.wrong_deg} deg off)")
    print(f"  {'chain':40} {'frames':>6} {'valid':>6} {'valid %':>8} {'max err deg':>12} {'wrong':>6}  faults")
    for t in table:
        faults = ", ".join(f"{k} {v}" for k, v in sorted(t["faults"].items())) or "-"
        print(f"  {t['chain']:40} {t['frames']:6} {t['valid']:6} {t['valid_pct']:8.1f} {t['max_error_deg']:12.4f} "
              f"{t['wrong']:6}  {faults}")
    if a.agreement_deg is not None:
        print(f"  firmware vs host reference: max {worst_agree:.6f} deg over common fixes (tolerance {a.agreement_deg}); "
              f"{residual_checks} fits above the firmware's residual bound ({a.rms_max:g} counts: fault 9 there)")

    if a.line_ratios:
        line_ratios(dumped, refs["host"], sensor, a.sun_q8, [pk["fields"]["frame"] for pk in replies])

    fw = table[0]
    if a.min_valid_stray is not None and fw["valid"] < a.min_valid_stray * fw["frames"]:
        failures.append(f"firmware: {fw['valid']} of {fw['frames']} valid, below {a.min_valid_stray:.1%}")
    if a.max_wrong_stray is not None and fw["wrong"] > a.max_wrong_stray:
        failures.append(f"firmware: {fw['wrong']} wrong fixes (at most {a.max_wrong_stray})")
    for t in table[:2]:
        if a.max_error_all is not None and t["valid"] and t["max_error_deg"] > a.max_error_all:
            failures.append(f"{t['chain']}: max error {t['max_error_deg']:.4f} deg above {a.max_error_all}")
        if a.min_valid_all is not None and t["valid"] < a.min_valid_all * t["frames"]:
            failures.append(f"{t['chain']}: {t['valid']} of {t['frames']} valid, below {a.min_valid_all:.0%}")
    if a.json:
        with open(a.json, "w") as f:
            json.dump({"table": table, "max_firmware_host_deg": worst_agree, "failures": failures}, f, indent=1)
    for m in failures[:20]:
        print("  FAIL " + m)
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
