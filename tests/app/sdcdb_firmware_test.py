#!/usr/bin/env python3
"""sdcdb (SDCC 4.2) on the SS-411 firmware, five modules, on the simulated board
(`iss8051 debug --sdcdb-server --board`): breakpoints on a function and on a C line of
another module, run and continue, C variables in XDATA, next, the call chain through the
server's `where` (sdcdb's own `where` cannot walk its stack: docs/DEBUGGING.md), and
continue until the firmware sends an NSP packet (`! uart`).

Needs, as sdcdb_session_test.py: the .cdb scope rewrite and the blocking-socket shim;
and --directory with the C sources and the generated .asm (sdcdb reads both).
Skipped (77) when sdcdb or a C compiler is missing or port 9756 is taken.

usage: sdcdb_firmware_test.py ISS8051 SOURCE_DIR IMAGE.ihx OBJ_DIR"""
import os
import re
import shutil
import socket
import subprocess
import sys
import tempfile


def line_of(path, text):
    for n, line in enumerate(open(path), 1):
        if text in line:
            return n
    raise SystemExit(f"{path}: no line with {text!r}")


def enclosing_function(path, line):
    """The name of the C function whose definition starts last before LINE (a definition
    starts in column 0: `type name(...)`)."""
    lines = open(path).read().split("\n")[:line]
    for text in reversed(lines):
        m = re.match(r"^(?:static\s+)?[A-Za-z_][\w\s\*]*?\b([A-Za-z_]\w*)\s*\(", text)
        if m and not text.rstrip().endswith(";"):
            return m.group(1)
    raise SystemExit(f"{path}: no function around line {line}")


def main():
    iss, src, image, objdir = (os.path.abspath(p) for p in sys.argv[1:5])
    if not shutil.which("sdcdb") or not shutil.which("cc"):
        print("sdcdb or cc not found")
        return 77
    s = socket.socket()
    s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    try:
        s.bind(("127.0.0.1", 9756))
    except OSError:
        print("port 9756 is in use")
        return 77
    finally:
        s.close()
    failures = []

    def check(cond, what):
        print(("ok   " if cond else "FAIL ") + what)
        if not cond:
            failures.append(what)

    d = tempfile.mkdtemp(prefix="iss8051_sdcdb_fw_")
    server = None
    try:
        stem = os.path.splitext(os.path.basename(image))[0]
        shutil.copy(image, os.path.join(d, stem + ".ihx"))
        cdb = os.path.splitext(image)[0] + ".cdb"
        text = open(cdb).read()
        open(os.path.join(d, stem + ".cdb"), "w").write(re.sub(r"\$([0-9]+)_[0-9]+\$", r"$\1$", text))
        subprocess.run(["cc", "-shared", "-fPIC", "-o", os.path.join(d, "shim.so"),
                        os.path.join(src, "tests", "data", "sdcdb_blocking_socket.c"), "-ldl"], check=True)
        algo = os.path.join(src, "firmware", "algo")
        app = os.path.join(src, "firmware", "app")
        bgd_line = line_of(os.path.join(algo, "ss411.c"), "    bgd = bg;")
        seg_call = line_of(os.path.join(app, "main.c"), "ss_segment(ss_image")
        caller = enclosing_function(os.path.join(app, "main.c"), seg_call)
        server = subprocess.Popen([iss, "debug", "--sdcdb-server", "--board", "--max-cycles", "300000000"], cwd=d,
                                  stderr=subprocess.PIPE, text=True)
        ready = server.stderr.readline()
        check("sdcdb server on 127.0.0.1:9756" in ready, f"the server listens ({ready.strip()})")
        cmds = (f"break ss_segment\nbreak ss411.c:{bgd_line}\nrun\nprint frame_counter\ncont\n"
                "! where\nnext\ncont\ncont\nprint frame_counter\n! uart\nquit\n")
        env = dict(os.environ, LD_PRELOAD=os.path.join(d, "shim.so"))
        r = subprocess.run(["sdcdb", f"--directory={app}:{algo}:{objdir}", stem], cwd=d, input=cmds,
                           capture_output=True, text=True, env=env, timeout=100)
        out = "\n".join(l for l in (r.stdout + r.stderr).splitlines() if "callStack" not in l)
        print(out)
        check(re.search(r"Breakpoint 1 at 0x[0-9a-f]+: file ss411\.c, line \d+\.", out) is not None,
              "a breakpoint on a function of another module than main's")
        check(f"Breakpoint 2 at" in out and f"file ss411.c, line {bgd_line}." in out, f"a breakpoint on ss411.c:{bgd_line}")
        check("Breakpoint 1, ss_segment() at ss411.c:" in out, "run stops at ss_segment")
        # frame_counter counts acquisitions: the first segmentation is of frame 1
        check("$1 = 1\n" in out + "\n", "print frame_counter (XDATA) is 1 at the first segmentation")
        check(f"Breakpoint 2, ss_segment() at ss411.c:{bgd_line}" in out, "continue stops on the C line")
        w = re.findall(r"^(?:\(sdcdb\) )?#(\d) 0x[0-9A-F]{4} <([A-Za-z_0-9]+)[^>]*> (\S+):(\d+)$", out, re.M)
        check(len(w) == 3 and [x[1] for x in w] == ["ss_segment", caller, "main"] and w[0][2] == "ss411.c" and
              w[1][2] == "main.c" and int(w[1][3]) == seg_call,
              f"! where: ss_segment called from {caller} (main.c:{seg_call}), from main ({w})")
        check(re.search(rf"^{bgd_line + 1}\s", out, re.M) is not None, f"next goes to line {bgd_line + 1}")
        check("$2 = 2\n" in out + "\n", "after two continues (the next frame's two breakpoints) frame_counter is 2")
        pk = re.search(r"UART0 packet, (\d+) bytes:((?: [0-9a-f]{2})+); PC 0x[0-9a-f]{4}", out)
        check(pk is not None and pk.group(2).split()[:2] == ["11", "40"] and int(pk.group(1)) == len(pk.group(2).split()),
              f"! uart: the firmware's next NSP packet, a reply to the host ({pk.group(0) if pk else None})")
        server.wait(timeout=10)
        check(server.returncode == 0, f"the server ends with the session (status {server.returncode})")
    finally:
        if server and server.poll() is None:
            server.kill()
        shutil.rmtree(d, ignore_errors=True)
    print(f"{len(failures)} failures")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
