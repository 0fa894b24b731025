#!/usr/bin/env python3
"""sdcdb (SDCC 4.2's source-level debugger) driving `iss8051 debug --sdcdb-server`: a
scripted session on a small SDCC program: a breakpoint on a C line, run, C variables in
XDATA and IRAM, step into a function, next over a call.

The fixture does two things the installed sdcdb 4.2 needs (docs/DEBUGGING.md):
  - rewrites the .cdb's scope levels ("$1_0$" -> "$1$"): sdcdb 4.2 cannot parse SDCC 4.2's;
  - preloads tests/data/sdcdb_blocking_socket.c so sdcdb's socket reads block until the
    NUL prompt (its non-blocking reads race with any simulator).
Skipped (77) when sdcdb or a C compiler is missing or port 9756 is taken.

usage: sdcdb_session_test.py ISS8051 SOURCE_DIR"""
import os
import re
import subprocess
import sys
import tempfile

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from debug_monitor_test import C_SOURCE, line_of  # noqa: E402
import sdcdb_fixture  # noqa: E402


def main():
    iss, src = sys.argv[1:3]
    why = sdcdb_fixture.skip_reason()
    if why:
        print(why)
        return 77
    check = sdcdb_fixture.Checks()
    d = tempfile.mkdtemp(prefix="iss8051_sdcdb_")
    server = None
    try:
        open(os.path.join(d, "prog.c"), "w").write(C_SOURCE)
        subprocess.run(["sdcc", "-mmcs51", "--debug", "prog.c"], cwd=d, check=True, capture_output=True)
        cdb = os.path.join(d, "prog.cdb")
        sdcdb_fixture.rewrite_cdb(cdb, cdb)
        shim = sdcdb_fixture.build_shim(src, d)
        server, ready = sdcdb_fixture.start_server(iss, d, ["--max-cycles", "2000000"])
        check("sdcdb server on 127.0.0.1:9756" in ready, f"the server listens ({ready.strip()})")
        cmds = f"break prog.c:{line_of('main_bump1')}\nrun\nprint xcount\nprint icount\nstep\nnext\nprint icount\nquit\n"
        out = sdcdb_fixture.run_sdcdb(["prog"], d, cmds, shim, 60)
        print(out)
        n1, n12, n13 = line_of("main_bump1"), line_of("bump_body"), line_of("bump_x")
        check(re.search(rf"Breakpoint 1 at 0x[0-9a-f]+: file prog.c, line {n1}\.", out) is not None,
              "sdcdb sets the breakpoint on the C line")
        check(f"Breakpoint 1, main() at prog.c:{n1}" in out, "run stops there")
        check("$1 = 4660" in out, "print xcount (XDATA 0x1234)")
        check("$2 = 0x05" in out, "print icount (IRAM 5)")
        check(f"bump () at prog.c:{n12}" in out, "step enters bump at its first line")
        check(f"bump () at prog.c:{n13}" in out, "next steps over add")
        check("$3 = 0x07" in out, "icount = 7 after add")
        check.server_ended(server)
    finally:
        sdcdb_fixture.stop(server, d)
    return check.status()


if __name__ == "__main__":
    sys.exit(main())
