#!/usr/bin/env python3
"""Benchmark driver: runs the cpu_bench image in s51 (ucsim) and in iss8051.

For each simulator the image is run --repeat times; the best (shortest) run
time is used.  Printed: a table of instructions, seconds and simulated million
instructions per second, and the ratio iss8051 / s51.

Run times:
  * s51: ucsim's own "Host usage: X sec" line, the wall time of the `run`
    command alone (no start-up, no loading).  The wall time of the whole
    process is shown too.
  * iss8051: "host_seconds" from the JSON report, the wall time of the
    simulation loop.  The process wall time is shown too.

With --firmware, also the SS-411 firmware on the board over a frame file, with
and without --profile (the audits' cost as a ratio); with --startup, the process
wall time of a run of one self-jump instruction (start-up to first
instruction, an upper bound: process start and exit included).

Exit status: 0 on success; 1 if a run fails, the simif outputs differ, the
optional host check fails, iss8051 is slower than --min-mips or runs at less
than --min-ratio times s51's speed.

Python 3 standard library only.
"""

import argparse
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time

SIMIF_ADDR = 0xFFFF


class BenchError(Exception):
    pass


# ------------------------------------------------------------------- s51 ---

def s51_command(s51, image, cpu_type, xtal):
    # -e commands are executed in order by the console; `run` blocks until the
    # program stops itself through the simif interface, then `state` prints
    # the instruction counter and `quit` ends the process.  stdin must not be
    # an interactive console (it is /dev/null here).
    return [s51, "-t", cpu_type, "-X", xtal,
            "-I", "if=xram[0x%x]" % SIMIF_ADDR,
            "-e", "run", "-e", "state", "-e", "quit",
            image]


def parse_s51(text, image):
    """Extracts the simif output, instruction count and run time from the
    console output of ucsim 0.6.4."""
    load = re.search(r"^\d+ words read from [^\n]*\n", text, re.M)
    stop = None
    for stop in re.finditer(r"\nStop at 0x[0-9a-fA-F]+: \((\d+)\) ([^\n]*)\n", text):
        pass
    if not load:
        raise BenchError("s51: image %s was not loaded:\n%s" % (image, text[-2000:]))
    if not stop:
        raise BenchError("s51: the simulation did not stop:\n%s" % text[-2000:])
    if "stopped itself" not in stop.group(2):
        raise BenchError("s51: unexpected stop reason: %s" % stop.group(0).strip())
    # ucsim prints "\nStop at ..." right after the last simif character.
    output = text[load.end():stop.start()]
    m_inst = re.search(r"^Inst= (\d+)", text[stop.end():], re.M)
    if not m_inst:
        raise BenchError("s51: no instruction count in `state` output:\n%s" % text[-2000:])
    m_host = re.search(r"^Host usage: ([0-9.eE+-]+) sec", text[stop.end():], re.M)
    m_ticks = re.search(r"^Simulated (\d+) ticks", text[stop.end():], re.M)
    return {
        "output": output,
        "instructions": int(m_inst.group(1)),
        "run_seconds": float(m_host.group(1)) if m_host else None,
        "ticks": int(m_ticks.group(1)) if m_ticks else None,
    }


def run_s51(args):
    cmd = s51_command(args.s51, args.image, args.s51_cpu, args.s51_xtal)
    t0 = time.perf_counter()
    try:
        p = subprocess.run(cmd, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                           stderr=subprocess.PIPE, timeout=args.timeout)
    except subprocess.TimeoutExpired:
        raise BenchError("s51: timed out after %s s" % args.timeout)
    wall = time.perf_counter() - t0
    text = p.stdout.decode("latin-1")
    if p.returncode != 0:
        raise BenchError("s51: exit status %d\n%s%s" % (p.returncode, text[-2000:],
                                                        p.stderr.decode("latin-1")))
    r = parse_s51(text, args.image)
    r["wall_seconds"] = wall
    r["seconds"] = r["run_seconds"] if r["run_seconds"] else wall
    r["cycles"] = r["ticks"]  # oscillator clocks
    return r


# --------------------------------------------------------------- iss8051 ---

def run_iss(args, device, tmpdir):
    # "DEVICE:core" runs the bare core (--core-only), to measure what the peripheral
    # blocks cost.
    dev, _, variant = device.partition(":")
    report_path = os.path.join(tmpdir, "report_%s_%s.json" % (dev, variant or "full"))
    if os.path.exists(report_path):
        os.unlink(report_path)
    cmd = [args.iss, "run", args.image, "--device", dev,
           "--simif", "0x%x" % SIMIF_ADDR, "--report", report_path] + args.iss_arg
    if variant == "core":
        cmd.append("--core-only")
    t0 = time.perf_counter()
    try:
        p = subprocess.run(cmd, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                           stderr=subprocess.PIPE, timeout=args.timeout)
    except subprocess.TimeoutExpired:
        raise BenchError("iss8051 (%s): timed out after %s s" % (device, args.timeout))
    wall = time.perf_counter() - t0
    err = p.stderr.decode("latin-1")
    if p.returncode != 0:
        raise BenchError("iss8051 (%s): exit status %d\n%s" % (device, p.returncode, err[-2000:]))
    try:
        with open(report_path) as f:
            rep = json.load(f)
    except (OSError, ValueError) as e:
        raise BenchError("iss8051 (%s): cannot read report %s: %s" % (device, report_path, e))
    for key in ("stop_reason", "cycles", "instructions", "host_seconds"):
        if key not in rep:
            raise BenchError("iss8051 (%s): report has no %r field" % (device, key))
    if rep["stop_reason"] != "simif_stop":
        raise BenchError("iss8051 (%s): stop_reason %r (pc %s), expected 'simif_stop'"
                         % (device, rep["stop_reason"], rep.get("pc")))
    output = p.stdout.decode("latin-1")
    if "simif_output" in rep and rep["simif_output"] != output:
        raise BenchError("iss8051 (%s): stdout %r differs from the report's simif_output %r"
                         % (device, output, rep["simif_output"]))
    host = float(rep["host_seconds"])
    return {
        "output": output,
        "instructions": int(rep["instructions"]),
        "cycles": int(rep["cycles"]),
        "run_seconds": host,
        "wall_seconds": wall,
        "seconds": host if host > 0 else wall,
        "warnings": rep.get("warnings", []),
        "sysclk_hz": rep.get("sysclk_hz"),
    }


# ------------------------------------------------------------ host check ---

FIELD_RE = re.compile(r"(\w+)=([0-9A-Fa-f]+)")


def float_of(bits_hex):
    import struct
    return struct.unpack("<f", struct.pack("<I", int(bits_hex, 16)))[0]


def host_check(args, sim_output, tmpdir):
    """Compiles cpu_bench.c for the host and compares its result line with
    the simulated one: integer fields exactly, float fields approximately
    (SDCC's float library rounds differently from IEEE hardware)."""
    exe = os.path.join(tmpdir, "cpu_bench_host")
    cmd = [args.host_cc, "-O1", "-std=c11", "-ffp-contract=off", "-DBENCH_HOST"]
    if args.bench_repeat:
        cmd.append("-DBENCH_REPEAT=%d" % args.bench_repeat)
    cmd += ["-o", exe, args.host_check]
    p = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    if p.returncode != 0:
        raise BenchError("host check: compile failed: %s\n%s" % (" ".join(cmd), p.stdout.decode()))
    host_out = subprocess.run([exe], stdout=subprocess.PIPE, check=True).stdout.decode("latin-1")
    h = dict(FIELD_RE.findall(host_out))
    s = dict(FIELD_RE.findall(sim_output))
    problems = []
    for k in ("r", "crc", "int", "srt"):
        if h.get(k) != s.get(k):
            problems.append("%s: host %s, simulated %s" % (k, h.get(k), s.get(k)))
    reps = int(h.get("r", "1"), 16)
    for k in ("flt", "lu"):
        if k not in s or k not in h:
            problems.append("%s missing" % k)
            continue
        hv, sv = float_of(h[k]), float_of(s[k])
        if abs(hv - sv) > 1e-4 * max(1.0, abs(hv)):
            problems.append("%s: host %g, simulated %g" % (k, hv, sv))
    if "err" in s:
        ev = float_of(s["err"])
        if not (0.0 <= ev <= 1e-3 * reps):  # LU residual sum, ~1e-4 per repetition
            problems.append("err: simulated LU error %g too large" % ev)
    if problems:
        raise BenchError("host check failed:\n  host:      %s\n  simulated: %s\n  %s"
                         % (host_out.strip(), sim_output.strip(), "\n  ".join(problems)))
    return host_out


# ------------------------------------------------------------- firmware ---

def run_firmware(args, profile, tmpdir):
    report_path = os.path.join(tmpdir, "fw_%s.json" % ("profile" if profile else "plain"))
    cmd = [args.iss, "run", args.firmware, "--frames", args.frames,
           "--frame-period", str(args.frame_period), "--max-cycles", str(args.fw_max_cycles),
           "--quiet", "--report", report_path]
    if profile:
        cmd.append("--profile")
    t0 = time.perf_counter()
    p = subprocess.run(cmd, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                       stderr=subprocess.PIPE, timeout=args.timeout)
    wall = time.perf_counter() - t0
    # The firmware loops forever: its run ends at --max-cycles (exit status 3).
    if p.returncode not in (0, 3):
        raise BenchError("iss8051 (firmware%s): exit status %d\n%s"
                         % (" --profile" if profile else "", p.returncode, p.stderr.decode("latin-1")[-2000:]))
    with open(report_path) as f:
        rep = json.load(f)
    host = float(rep["host_seconds"])
    return {"output": "", "instructions": int(rep["instructions"]), "cycles": int(rep["cycles"]),
            "run_seconds": host, "wall_seconds": wall, "seconds": host if host > 0 else wall,
            "warnings": []}


def time_process(cmd, runs, what):
    best = None
    for _ in range(runs):
        t0 = time.perf_counter()
        p = subprocess.run(cmd, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
        wall = time.perf_counter() - t0
        if p.returncode != 0:
            raise BenchError("%s: exit status %d\n%s" % (what, p.returncode, p.stderr.decode("latin-1")))
        best = wall if best is None else min(best, wall)
    return best


def run_startup(args):
    """Best wall time of a one-instruction run, and of an empty process (`true`) in the
    same run: the difference is iss8051's own start-up (process creation, which this
    machine's load makes slow, is in both)."""
    cmd = [args.iss, "run", args.startup, "--stop-on-self-jump", "--quiet", "--no-symbols"]
    run = time_process(cmd, args.startup_runs, "iss8051 (start-up)")
    true = shutil.which("true")
    empty = time_process([true], args.startup_runs, "true") if true else None
    return run, empty


# ------------------------------------------------------------------ main ---

def best_of(n, fn):
    best = None
    outputs = set()
    for _ in range(n):
        r = fn()
        outputs.add(r["output"])
        if best is None or r["seconds"] < best["seconds"]:
            best = r
    if len(outputs) != 1:
        raise BenchError("simif output is not stable between repetitions: %r" % sorted(outputs))
    return best


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--iss", help="path of the iss8051 executable")
    ap.add_argument("--s51", default=shutil.which("s51"), help="path of s51 (default: from PATH)")
    ap.add_argument("--image", required=True, help="the benchmark image (.ihx)")
    ap.add_argument("--repeat", type=int, default=3, help="runs per simulator, best time used (default 3)")
    ap.add_argument("--min-mips", type=float, default=0.0,
                    help="fail if iss8051 (8052) runs slower than this many M instr/s (default 0: no check)")
    ap.add_argument("--devices", default="8052,c8051f411:core,c8051f411",
                    help="comma-separated iss8051 devices, DEVICE:core for the bare core "
                         "(default 8052,c8051f411:core,c8051f411); the first is compared with s51")
    ap.add_argument("--iss-arg", action="append", default=[],
                    help="extra argument for `iss8051 run` (repeatable; write --iss-arg=--timing --iss-arg=classic)")
    ap.add_argument("--s51-cpu", default="8052", help="s51 -t CPU type (default 8052)")
    ap.add_argument("--s51-xtal", default="12M", help="s51 -X crystal frequency (default 12M)")
    ap.add_argument("--skip-s51", action="store_true", help="do not run s51")
    ap.add_argument("--skip-iss", action="store_true", help="do not run iss8051")
    ap.add_argument("--timeout", type=float, default=300.0, help="timeout per run in seconds (default 300)")
    ap.add_argument("--host-check", metavar="CPU_BENCH_C",
                    help="also compile this cpu_bench.c for the host and check the simulated result")
    ap.add_argument("--host-cc", default="cc", help="host C compiler for --host-check (default cc)")
    ap.add_argument("--bench-repeat", type=int, default=0,
                    help="BENCH_REPEAT the image was built with, if not the default (for --host-check)")
    ap.add_argument("--json", metavar="FILE", help="write the results as JSON")
    ap.add_argument("--min-ratio", type=float, default=0.0,
                    help="fail if the first iss8051 device runs at less than this many times s51's speed")
    ap.add_argument("--firmware", metavar="IHX", help="also run this SS-411 firmware image on the board, "
                    "with and without --profile")
    ap.add_argument("--frames", help="frame file for --firmware")
    ap.add_argument("--frame-period", type=float, default=0.15, help="seconds per frame for --firmware (default 0.15)")
    ap.add_argument("--fw-max-cycles", type=int, default=147000000, help="--max-cycles for --firmware")
    ap.add_argument("--startup", metavar="IHX", help="also time a one-instruction run of this image (no symbols)")
    ap.add_argument("--startup-runs", type=int, default=20, help="runs for --startup, best used (default 20)")
    ap.add_argument("--baseline", metavar="JSON:NAME",
                    help="also print each iss8051 result as a percentage of result NAME in an earlier --json file")
    args = ap.parse_args(argv)

    if args.repeat < 1:
        ap.error("--repeat must be at least 1")
    if not os.path.isfile(args.image):
        ap.error("image %s does not exist" % args.image)
    if not args.skip_s51 and not args.s51:
        ap.error("s51 not found; give --s51 or --skip-s51")
    if not args.skip_iss and not args.iss:
        ap.error("give --iss or --skip-iss")
    if args.skip_iss and args.skip_s51:
        ap.error("nothing to run")
    if not any(a.startswith("--max-cycles") for a in args.iss_arg):
        # the runner stops runaway programs at 2e9 cycles by default; the
        # benchmark must never be cut short by that
        args.iss_arg += ["--max-cycles", str(10**12)]

    results = []  # (name, result)
    try:
        with tempfile.TemporaryDirectory(prefix="iss_bench_") as tmpdir:
            if not args.skip_s51:
                r = best_of(args.repeat, lambda: run_s51(args))
                results.append(("s51 (%s)" % args.s51_cpu, r))
            if not args.skip_iss:
                for dev in [d.strip() for d in args.devices.split(",") if d.strip()]:
                    r = best_of(args.repeat, lambda dev=dev: run_iss(args, dev, tmpdir))
                    results.append(("iss8051 (%s)" % dev, r))
            fw = []
            if args.firmware and not args.skip_iss:
                for prof in (False, True):
                    r = best_of(args.repeat, lambda prof=prof: run_firmware(args, prof, tmpdir))
                    fw.append(("ss411 firmware%s" % (" --profile" if prof else ""), r))
            startup = run_startup(args) if args.startup and not args.skip_iss else None

            ref_name, ref = results[0]
            print("simif output: %s" % ref["output"].rstrip("\n"))
            mismatch = [(n, r) for n, r in results[1:] if r["output"] != ref["output"]]
            host_out = None
            if args.host_check:
                host_out = host_check(args, ref["output"], tmpdir)
                print("host check:   OK (host: %s)" % host_out.strip())
    except BenchError as e:
        print("run_bench: error: %s" % e, file=sys.stderr)
        return 1

    print()
    hdr = "%-22s %14s %14s %10s %10s %10s" % ("simulator", "instructions", "cycles",
                                              "run s", "process s", "M instr/s")
    print(hdr)
    print("-" * len(hdr))
    for name, r in results + fw:
        r["mips"] = r["instructions"] / r["seconds"] / 1e6 if r["seconds"] > 0 else float("inf")
        cycles = "-" if r["cycles"] is None else str(r["cycles"])
        print("%-22s %14d %14s %10.3f %10.3f %10.2f" % (name, r["instructions"], cycles,
                                                         r["seconds"], r["wall_seconds"], r["mips"]))
    print("(best of %d runs each; 'run s' = s51 'Host usage' / iss8051 host_seconds;"
          " cycles = s51 ticks / iss8051 SYSCLK cycles)" % args.repeat)

    if fw:
        plain, prof = fw[0][1], fw[1][1]
        print("firmware: --profile runs at %.1f%% of the unprofiled speed (%.2f vs %.2f M instr/s); "
              "%.0f frames (%.2f simulated s) of the frame file: %.2f s process wall unprofiled"
              % (100.0 * prof["mips"] / plain["mips"], prof["mips"], plain["mips"],
                 args.fw_max_cycles / 49e6 / args.frame_period, args.fw_max_cycles / 49e6, plain["wall_seconds"]))
    empty = None
    if startup is not None:
        startup, empty = startup
        print("start-up: %.2f ms from process start to exit after one instruction (%s, no symbols; best of %d)"
              % (startup * 1e3, os.path.basename(args.startup), args.startup_runs))
        if empty is not None:
            print("start-up: an empty process (true) takes %.2f ms in the same run: %.2f ms are iss8051's own"
                  % (empty * 1e3, (startup - empty) * 1e3))

    status = 0
    s51_r = next((r for n, r in results if n.startswith("s51")), None)
    iss_rs = [(n, r) for n, r in results if n.startswith("iss8051")]
    if s51_r:
        print()
        for name, r in iss_rs:
            print("ratio %s / s51: %.2fx" % (name, r["mips"] / s51_r["mips"]))
            d = r["instructions"] - s51_r["instructions"]
            if d:
                print("note: %s executed %+d instructions relative to s51" % (name, d))

    by_name = dict(iss_rs)
    for name, r in iss_rs:
        core = by_name.get(name.replace(")", ":core)"))
        if core and core is not r:
            print("peripherals: %s runs at %.1f%% of the bare core's speed (%.2f vs %.2f M instr/s)"
                  % (name, 100.0 * r["mips"] / core["mips"], r["mips"], core["mips"]))

    if args.baseline:
        path, _, bname = args.baseline.partition(":")
        try:
            with open(path) as f:
                base = next(x for x in json.load(f)["results"] if x["name"] == bname)
        except (OSError, ValueError, StopIteration, KeyError) as e:
            print("run_bench: error: --baseline %s: %s" % (args.baseline, e or "no such result"), file=sys.stderr)
            return 1
        for name, r in iss_rs:
            print("%s runs at %.1f%% of %s's speed (%.2f vs %.2f M instr/s)"
                  % (name, 100.0 * r["mips"] / base["mips"], bname, r["mips"], base["mips"]))

    for name, r in iss_rs:
        for w in r.get("warnings", []):
            msg = w.get("message", w) if isinstance(w, dict) else w
            print("warning: %s: %s" % (name, msg), file=sys.stderr)

    if mismatch:
        status = 1
        for n, r in mismatch:
            print("run_bench: error: simif output of %s differs from %s:\n  %s: %r\n  %s: %r"
                  % (n, ref_name, ref_name, ref["output"], n, r["output"]), file=sys.stderr)

    if args.min_ratio > 0 and iss_rs and s51_r:
        name, r = iss_rs[0]
        ratio = r["mips"] / s51_r["mips"]
        if ratio < args.min_ratio:
            print("run_bench: error: %s runs at %.2fx s51, below --min-ratio %.1f" % (name, ratio, args.min_ratio),
                  file=sys.stderr)
            status = 1

    if args.min_mips > 0 and iss_rs:
        name, r = iss_rs[0]
        if r["mips"] < args.min_mips:
            print("run_bench: error: %s runs at %.2f M instr/s, below --min-mips %.2f"
                  % (name, r["mips"], args.min_mips), file=sys.stderr)
            status = 1

    if args.json:
        data = {
            "image": args.image,
            "repeat": args.repeat,
            "results": [dict(name=n, **{k: v for k, v in r.items()}) for n, r in results + fw],
            "startup_seconds": startup,
            "empty_process_seconds": empty,
            "host_check": host_out,
            "ok": status == 0,
        }
        if s51_r:
            data["ratios"] = {n: r["mips"] / s51_r["mips"] for n, r in iss_rs}
        with open(args.json, "w") as f:
            json.dump(data, f, indent=2)
    return status


if __name__ == "__main__":
    sys.exit(main())
