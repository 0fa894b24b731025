#!/usr/bin/env python3
"""The SS-411 firmware under injected faults and garbage on its serial line (issue 16,
docs/RELIABILITY.md "The firmware's defences"). One case per run:

    ss411_faults.py --iss ISS --fw IHX [--campaign scripts/upset_campaign.py] CASE

Cases (each asserts what the firmware did afterwards, from the run's report):
  upsets        60 random upsets (seed 16) through scripts/upset_campaign.py --check: no
                wrong SUN_VECTOR with the valid bit, all recovered or reset within 100 ms
  pc_upsets     30 upsets of the PC (seed 7), the same checks
  stuck_clk     the detector's CLK (P1.1) stuck low for 100 ms: no valid vector from the bad
                images, a correct valid one within a frame period after the pin is freed
  stuck_si      the detector's SI (P1.0) stuck high for 100 ms: the same (the UART pins
                stuck change nothing in the simulator: its NSP host bypasses the pins)
  brownout      VDD at 1.5 V for 2 ms: a VDD monitor reset named in the report, then a
                correct valid vector within a frame period
  clkmul_loss   the clock multiplier lost: a missing-clock reset, then a correct vector
                within a frame period
  uart_corrupt  three bytes of a reply corrupted: the host rejects that frame (CRC), the
                next SUN_VECTOR is valid and correct
  garbage       20 random byte streams (0.5-2 kB, fixed seeds) on the line: the first
                command after each is answered, and a correct valid vector comes within a
                frame period
  known_bugs    EXPOSURE 65535 is NACKed and not applied; a CRC command does not lose the
                PINGs sent while it runs; a frame left without its closing FEND does not
                cost the next PING
"""
import argparse
import json
import math
import os
import random
import subprocess
import sys
import tempfile

FRAME = 0.1          # s: the frame period (the host's measurement period)
WRONG_DEG = 0.05
HZ = 49e6


def run(a, tmp, script, extra, cycles="25M"):
    path = os.path.join(tmp, "s.nsp")
    with open(path, "w") as f:
        f.write(script)
    rep = os.path.join(tmp, "r.json")
    cmd = [a.iss, "run", a.fw, "--sun", "20,30", "--nsp-script", path, "--max-cycles", cycles, "--quiet",
           "--nsp-timeout", "0.02", "--report", rep] + extra
    p = subprocess.run(cmd, capture_output=True, timeout=300)
    assert p.returncode in (0, 3, 4, 5), f"{' '.join(cmd)}: exit {p.returncode}\n{p.stderr.decode()[-500:]}"
    with open(rep) as f:
        return json.load(f)


def t_of(p):
    return p["start_s"]


def truth(a, tmp):
    j = run(a, tmp, "every 20ms from 60ms SUN_VECTOR\n", [], "5M")
    return next(p["truth"] for p in j["packets"] if "truth" in p)


def angle(v, w):
    c = sum(x * y for x, y in zip(v, w)) / math.sqrt(sum(x * x for x in v) * sum(x * x for x in w))
    return math.degrees(math.acos(max(-1, min(1, c))))


def sun_replies(j, after=0.0):
    """(time, valid, correct-or-None) of every SUN_VECTOR reply from `after` on."""
    out = []
    for p in j["packets"]:
        if p.get("dir") == "from_chip" and p.get("command") == "SUN_VECTOR" and p.get("ack") and t_of(p) >= after:
            f = p["fields"]
            out.append((t_of(p), bool(f["status"] & 1), f))
    return out


def no_wrong_valid(j, sun):
    for t, valid, f in sun_replies(j):
        if valid:
            v = (f["x"], f["y"], f["z"])
            assert abs(math.sqrt(sum(x * x for x in v)) - 1) < 1e-3 and angle(v, sun) < WRONG_DEG, \
                f"wrong valid sun vector at {t:.4f} s: {f}"


def first_correct(j, sun, after):
    for t, valid, f in sun_replies(j, after):
        if valid and angle((f["x"], f["y"], f["z"]), sun) < WRONG_DEG:
            return t
    return None


def resets(j):
    """(time, cause) of each reset; the time of those after the injection counts from it at
    49 MHz (the clock is 49 MHz until the first reset after it)."""
    i = j.get("injections", [{}])[0]
    base = (i["at_s"], i["cycle"]) if i.get("fired") else (0.0, 0)
    return [(base[0] + (r["cycle"] - base[1]) / HZ, r["cause"]) for r in j.get("resets", [])]


def inj(j):
    (i,) = j["injections"]
    assert i["fired"], i
    return i


def expect_recovery(j, sun, after, what):
    t = first_correct(j, sun, after)
    assert t is not None, f"{what}: no correct valid sun vector after {after:.4f} s"
    assert t - after <= FRAME, f"{what}: the first correct valid sun vector came {1e3 * (t - after):.1f} ms later"
    print(f"{what}: correct valid sun vector {1e3 * (t - after):.1f} ms after {after:.4f} s")


POLL = "every 10ms from 60ms SUN_VECTOR\n"


def case_upsets(a, tmp, n=60, seed=16, space=None):
    cmd = [sys.executable, a.campaign, "--iss", a.iss, "--fw", a.fw, "-n", str(n), "--seed", str(seed), "--check",
           "-j", "2"]
    if space:
        cmd += ["--space", space]
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    print(p.stdout, p.stderr[-2000:])
    assert p.returncode == 0, "the campaign failed its checks"
    assert "| all | %d |" % n in p.stdout


def case_pc_upsets(a, tmp):
    case_upsets(a, tmp, 30, 7, "pc")


def case_stuck_clk(a, tmp):
    sun = truth(a, tmp)
    j = run(a, tmp, POLL, ["--inject", "stuck,pin=P1.1,level=0,at=150ms,for=100ms"], "30M")
    i = inj(j)
    no_wrong_valid(j, sun)
    bad = [r for r in sun_replies(j, 0.15) if r[0] < 0.26 and not r[1]]
    assert bad, "the images read with CLK stuck gave no invalid status"
    print(f"{i['what']}: {len(bad)} replies without the valid bit, first fault {bad[0][2]['fault']}")
    expect_recovery(j, sun, 0.25, "CLK freed")


def case_stuck_si(a, tmp):
    sun = truth(a, tmp)
    j = run(a, tmp, POLL, ["--inject", "stuck,pin=P1.0,level=1,at=150ms,for=100ms"], "30M")
    i = inj(j)
    no_wrong_valid(j, sun)
    bad = [r for r in sun_replies(j, 0.15) if r[0] < 0.26 and not r[1]]
    assert bad, "the images read with SI stuck gave no invalid status"
    print(f"{i['what']}: {len(bad)} replies without the valid bit, status {bad[0][2]['status']}")
    expect_recovery(j, sun, 0.25, "SI freed")


def reset_case(a, tmp, spec, cause, latest_s, what):
    """An injection at 150 ms that must reset the chip with CAUSE by LATEST_S, no wrong
    valid vector meanwhile, then valid fixes again."""
    sun = truth(a, tmp)
    j = run(a, tmp, POLL, ["--inject", spec])
    inj(j)
    no_wrong_valid(j, sun)
    r = resets(j)
    assert r and r[0][1] == cause and 0.15 <= r[0][0] <= latest_s, r
    print(f"{what}: reset '{r[0][1]}' at {r[0][0]:.4f} s")
    return j, sun


def case_brownout(a, tmp):
    # the VDD monitor holds the chip in reset while VDD is low: RSTSRC.PORSF, "power_on"
    j, sun = reset_case(a, tmp, "brownout,at=150ms,volts=1.5,for=2ms", "power_on", 0.152, "brown-out")
    expect_recovery(j, sun, 0.152, "after the brown-out")


def case_clkmul_loss(a, tmp):
    j, sun = reset_case(a, tmp, "clkmul-loss,at=150ms", "missing_clock", 0.151, "clock multiplier lost")
    expect_recovery(j, sun, 0.15, "after the clock loss")


def case_uart_corrupt(a, tmp):
    sun = truth(a, tmp)
    j = run(a, tmp, POLL, ["--inject", "uart-corrupt,at=150ms,bytes=3,mask=0x10"])
    inj(j)
    no_wrong_valid(j, sun)
    # the reply to the command at 150 ms starts with the corrupted bytes: the host rejects
    # it (CRC, framing) or, its opening FEND lost, never sees it (a timeout)
    lost = [p for p in j["packets"] if p.get("dir") == "to_chip" and 0.13 <= t_of(p) < 0.17 and p["reply"] == "timeout"]
    rej = [p for p in j["packets"] if p.get("dir") == "from_chip" and "error" in p and 0.15 <= t_of(p) < 0.17]
    assert lost or rej, "no reply was rejected or lost after the corruption"
    print(f"corrupted reply: {'rejected: ' + rej[0]['error'] if rej else 'lost (the command timed out)'}")
    expect_recovery(j, sun, 0.19, "after the corrupted reply")


def case_garbage(a, tmp):
    sun = truth(a, tmp)
    for seed in range(20):
        rng = random.Random(1600 + seed)
        n = rng.randrange(500, 2000)
        data = bytes(rng.randrange(256) for _ in range(n))
        lines, t = [], 60.0
        for k in range(0, n, 100):
            chunk = data[k:k + 100]
            lines.append(f"at {t:.3f}ms RAW wire timeout=1ms " + " ".join(f"{b:02X}" for b in chunk))
            t += len(chunk) * 0.0875 + 0.1
        end = t + 1
        lines.append(f"at {end:.3f}ms PING timeout=20ms")
        lines.append(f"every 10ms from {end + 20:.3f}ms SUN_VECTOR")
        j = run(a, tmp, "\n".join(lines) + "\n", [], "20M")
        no_wrong_valid(j, sun)
        pings = [p for p in j["packets"] if p.get("dir") == "to_chip" and p.get("command") == "PING"]
        assert pings and pings[0]["reply"] == "ack", f"seed {seed}: the PING after {n} garbage bytes: {pings[:1]}"
        assert not resets(j), f"seed {seed}: garbage reset the firmware: {resets(j)}"
        expect_recovery(j, sun, end / 1e3, f"seed {seed}, {n} garbage bytes, PING latency "
                                            f"{1e3 * pings[0]['latency_s']:.2f} ms;")


def case_known_bugs(a, tmp):
    # EXPOSURE 65535: NACK 3, and CONFIG still reads the automatic exposure
    j = run(a, tmp, "at 50ms APP_COMMAND id=1 u16=65535\nat 60ms APP_TELEMETRY id=1\n", [], "5M")
    replies = [p for p in j["packets"] if p.get("dir") == "from_chip"]
    assert replies[0]["ack"] is False and replies[0]["data"].startswith("03"), replies[0]
    cfg = replies[1]
    assert cfg["ack"] and cfg["data"].split()[1:3] == ["00", "00"], cfg   # id 1, exposure_us 0
    print("EXPOSURE 65535: NACK 3, exposure_us still 0")
    # CRC while PINGs arrive: every command answered, the CRC within 20 ms
    lines = ["at 100ms CRC timeout=50ms"] + [f"at {102 + 3 * k}ms PING timeout=20ms" for k in range(10)]
    j = run(a, tmp, "\n".join(lines) + "\n", [], "15M")
    cmds = [p for p in j["packets"] if p.get("dir") == "to_chip"]
    assert all(p["reply"] == "ack" for p in cmds), [(p["command"], p["reply"]) for p in cmds]
    crc = next(p for p in cmds if p["command"] == "CRC")
    assert crc["latency_s"] < 0.03, crc["latency_s"]
    print(f"CRC answered after {1e3 * crc['latency_s']:.2f} ms, the 10 PINGs meanwhile answered")
    # an unterminated frame, then PINGs: the first one answered
    j = run(a, tmp, "at 50ms RAW wire timeout=1ms C0 40 11 84 01 02\nat 60ms PING\nat 80ms PING\n", [], "5M")
    pings = [p for p in j["packets"] if p.get("dir") == "to_chip" and p.get("command") == "PING"]
    assert [p["reply"] for p in pings] == ["ack", "ack"], [p["reply"] for p in pings]
    print("unterminated frame: both PINGs answered")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--iss", required=True)
    ap.add_argument("--fw", required=True)
    ap.add_argument("--campaign", default=os.path.join(os.path.dirname(__file__), "../../scripts/upset_campaign.py"))
    ap.add_argument("case", choices=[n[5:] for n in globals() if n.startswith("case_")])
    a = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        globals()["case_" + a.case](a, tmp)
    print("ok")


if __name__ == "__main__":
    main()
