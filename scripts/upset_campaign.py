#!/usr/bin/env python3
"""Single-event-upset campaign on the SS-411 firmware (docs/RELIABILITY.md).

Runs the firmware N times on the simulator, each run with one bit flipped at a random
time between 100 and 200 ms (iss8051 run --inject seu,...,at=100ms..200ms --inject-seed K)
of a 0.41 s run (20M cycles at 49 MHz), a static sun at 20/30 deg, while the NSP host asks
for a sun vector every 10 ms from 100 ms, and prints how the firmware fared, per space and
in total. The space of each upset is drawn in proportion to its bits (IRAM 256 bytes, XRAM
as the device has, the 128 SFR addresses, the 16-bit PC), as a particle would choose.

Each upset is classified here from the run's report (its resets and every SUN_VECTOR reply
after the upset), each reply checked against the truth of a run without the upset:
  wrong_valid     a SUN_VECTOR with the valid bit more than 0.05 deg off the truth, or not
                  of unit length: the failure the firmware must never show
  hang            no correct valid SUN_VECTOR after the upset (and no reset)
  watchdog_reset  the watchdog reset the chip; reset: another reset (software after a
                  failed check, flash error, ...), named in "reset causes"
  detected        some replies after the upset were not valid (a failed check, a fault) or
                  were rejected by the host (bad CRC) or missing, then correct valid ones
  no_effect       every reply after the upset was valid and correct
Time to recovery: from the upset to the first correct valid reply after which every reply
is correct and valid. With --check, the script fails unless there is no wrong_valid and no
hang and every upset either reset within one frame period (--frame-period, 100 ms: the
host's measurement period in the flight schedule) or recovered within one.

    scripts/upset_campaign.py --iss build/iss8051/iss8051 --fw build/firmware/asm/ss411_asm.ihx [-n 1000] [-j 2]
                              [--space iram|xram|sfr|pc] [--seed 411] [--check] [--json FILE]
"""
import argparse
import collections
import concurrent.futures
import json
import math
import os
import random
import subprocess
import sys
import tempfile

OUTCOMES = ["no_effect", "detected", "watchdog_reset", "reset", "hang", "wrong_valid"]
WRONG_DEG = 0.05
SCRIPT = "every 10ms from 100ms SUN_VECTOR\n"


def run(iss, fw, script, report, extra):
    cmd = [iss, "run", fw, "--sun", "20,30", "--nsp-script", script, "--max-cycles", "20M", "--quiet", "--no-symbols",
           "--report", report] + extra
    p = subprocess.run(cmd, capture_output=True, timeout=600)
    if p.returncode not in (0, 3, 4, 5):
        raise RuntimeError(f"exit {p.returncode}: {p.stderr.decode(errors='replace')[-300:]}")
    with open(report) as f:
        j = json.load(f)
    os.remove(report)
    return j


def angle_deg(a, b):
    na = math.sqrt(sum(x * x for x in a))
    nb = math.sqrt(sum(x * x for x in b))
    c = sum(x * y for x, y in zip(a, b)) / (na * nb)
    return math.degrees(math.acos(max(-1.0, min(1.0, c))))


def classify(j, truth, frame_period):
    """Outcome, time to recovery (s), time to the first reset (s) of the report's one upset."""
    hz = j["sysclk_hz"]
    inj = j["injections"][0]
    if not inj.get("fired"):
        return {"outcome": "not_reached"}
    t0 = inj["cycle"] / hz
    resets = [r for r in j.get("resets", []) if r.get("cycle", 0) >= inj["cycle"]]
    events = []  # (time, good)
    wrong = 0
    for p in j.get("packets", []):
        t = p.get("start_cycle", 0) / hz
        if t < t0:
            continue
        if p.get("dir") == "to_chip":
            if p.get("reply") == "timeout":
                events.append((t, False))
            continue
        if "error" in p:  # a frame the host rejected (bad CRC, framing)
            events.append((t, False))
            continue
        if p.get("command") != "SUN_VECTOR" or not p.get("ack") or "status" not in p.get("fields", {}):
            continue
        f = p["fields"]
        if not f["status"] & 1:
            events.append((t, False))
            continue
        v = (f["x"], f["y"], f["z"])
        norm = math.sqrt(sum(x * x for x in v))
        if abs(norm - 1) > 1e-3 or angle_deg(v, truth) > WRONG_DEG:
            wrong += 1
            events.append((t, False))
        else:
            events.append((t, True))
    events.sort()
    recovery = None
    for k in range(len(events) - 1, -1, -1):
        if not events[k][1]:
            break
        recovery = events[k][0] - t0
    bad = any(not g for _, g in events)
    row = {"what": inj.get("what", ""), "t_s": round(t0, 6)}
    if recovery is not None:
        row["recovery_ms"] = round(recovery * 1e3, 3)
    if resets:
        row["reset_cause"] = resets[0].get("cause", "")
        row["reset_ms"] = round((resets[0]["cycle"] / hz - t0) * 1e3, 3)
    if wrong:
        row["outcome"] = "wrong_valid"
    elif resets:
        row["outcome"] = "watchdog_reset" if row["reset_cause"] == "watchdog" else "reset"
    elif recovery is None:
        row["outcome"] = "hang"
    else:
        row["outcome"] = "detected" if bad else "no_effect"
    in_bound = (resets and row["reset_ms"] <= frame_period * 1e3) or (
        recovery is not None and recovery <= frame_period)
    row["within_frame"] = bool(in_bound) and recovery is not None
    return row


def one(iss, fw, script, k, space, tmp, truth, frame_period):
    try:
        j = run(iss, fw, script, os.path.join(tmp, f"r{k}.json"),
                ["--inject", f"seu,space={space},at=100ms..200ms", "--inject-seed", str(k)])
    except (RuntimeError, subprocess.TimeoutExpired) as e:
        return {"space": space, "inject_seed": k, "outcome": "error", "what": str(e)}
    row = classify(j, truth, frame_period)
    row.update({"space": space, "inject_seed": k})
    return row


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--iss", required=True)
    ap.add_argument("--fw", required=True)
    ap.add_argument("-n", type=int, default=1000)
    ap.add_argument("-j", type=int, default=2)
    ap.add_argument("--seed", type=int, default=411)
    ap.add_argument("--space", choices=["iram", "xram", "sfr", "pc"], help="every upset in this space")
    ap.add_argument("--frame-period", type=float, default=0.1, help="seconds (the bound on reset and recovery)")
    ap.add_argument("--check", action="store_true", help="fail unless no wrong_valid, no hang, all within a frame")
    ap.add_argument("--json", help="write every upset and its outcome here")
    a = ap.parse_args()
    rng = random.Random(a.seed)
    weights = {"iram": 256 * 8, "xram": 2048 * 8, "sfr": 128 * 8, "pc": 16}
    spaces = [a.space] * a.n if a.space else rng.choices(list(weights), weights=list(weights.values()), k=a.n)
    table = collections.defaultdict(collections.Counter)
    worst = collections.defaultdict(float)
    causes = collections.Counter()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        script = os.path.join(tmp, "campaign.nsp")
        with open(script, "w") as f:
            f.write(SCRIPT)
        # the truth: the first valid sun vector of a run without an upset
        golden = run(a.iss, a.fw, script, os.path.join(tmp, "golden.json"), [])
        truth = next(p["truth"] for p in golden["packets"] if "truth" in p)
        with concurrent.futures.ThreadPoolExecutor(a.j) as ex:
            futs = [ex.submit(one, a.iss, a.fw, script, a.seed * 100000 + k, s, tmp, truth, a.frame_period)
                    for k, s in enumerate(spaces)]
            for i, fu in enumerate(concurrent.futures.as_completed(futs)):
                r = fu.result()
                rows.append(r)
                s = r["space"]
                table[s][r["outcome"]] += 1
                if "reset_cause" in r:
                    causes[r["reset_cause"]] += 1
                if "recovery_ms" in r:
                    worst[s] = max(worst[s], r["recovery_ms"])
                if r["outcome"] == "error":
                    print("error:", r["what"], file=sys.stderr)
                if (i + 1) % 100 == 0:
                    print(f"{i + 1}/{a.n} upsets", file=sys.stderr)
    cols = [o for o in OUTCOMES + ["not_reached", "error"] if o in OUTCOMES or any(table[s][o] for s in table)]
    print(f"| space | upsets | {' | '.join(cols)} | max recovery ms |")
    print("|---|---|" + "---|" * len(cols) + "---|")
    total = collections.Counter()
    for s in weights:
        if s not in table:
            continue
        total.update(table[s])
        print(f"| {s} | {sum(table[s].values())} | " + " | ".join(str(table[s][o]) for o in cols) +
              f" | {worst[s]:.1f} |")
    print(f"| all | {sum(total.values())} | " + " | ".join(str(total[o]) for o in cols) +
          f" | {max(worst.values(), default=0):.1f} |")
    resets = [r for r in rows if "reset_ms" in r]
    if causes:
        print("\nreset causes: " + ", ".join(f"{c} {n}" for c, n in causes.most_common()) +
              f"; longest upset-to-reset {max(r['reset_ms'] for r in resets):.1f} ms")
    late = [r for r in rows if r["outcome"] != "error" and not r.get("within_frame")]
    print(f"frame period {a.frame_period * 1e3:g} ms: {len(rows) - len(late)} of {len(rows)} upsets recovered "
          f"(or reset) within it")
    for r in late[:10]:
        print("  not within:", json.dumps(r), file=sys.stderr)
    if a.json:
        with open(a.json, "w") as f:
            json.dump(sorted(rows, key=lambda r: r["inject_seed"]), f, indent=1)
    if total["error"]:
        return 1
    if a.check and (total["wrong_valid"] or total["hang"] or late):
        print("FAILED: " + ", ".join(f"{n} {o}" for o, n in (("wrong_valid", total["wrong_valid"]),
                                                            ("hang", total["hang"]), ("late", len(late))) if n))
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
