"""What the sdcdb ctests share (docs/DEBUGGING.md): the checks before a session (sdcdb and
a C compiler present, port 9756 free), the two things the installed sdcdb 4.2 needs (the
.cdb scope rewrite, the blocking-socket shim), the server, the sdcdb run and the results."""
import os
import re
import shutil
import socket
import subprocess

PORT = 9756


def skip_reason():
    """Why a session cannot run here (the test then exits 77), or None."""
    if not shutil.which("sdcdb") or not shutil.which("cc"):
        return "sdcdb or cc not found"
    s = socket.socket()
    s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)  # as the server binds (TIME_WAIT is fine)
    try:
        s.bind(("127.0.0.1", PORT))
    except OSError:
        return f"port {PORT} is in use"
    finally:
        s.close()
    return None


def rewrite_cdb(src, dst):
    """sdcdb 4.2 cannot parse SDCC 4.2's scope levels ("$1_0$" -> "$1$")."""
    text = open(src).read()
    open(dst, "w").write(re.sub(r"\$([0-9]+)_[0-9]+\$", r"$\1$", text))


def build_shim(source_dir, d):
    """The LD_PRELOAD shim that makes sdcdb's socket reads block until the NUL prompt."""
    shim = os.path.join(d, "shim.so")
    subprocess.run(["cc", "-shared", "-fPIC", "-o", shim,
                    os.path.join(source_dir, "tests", "data", "sdcdb_blocking_socket.c"), "-ldl"], check=True)
    return shim


def start_server(iss, cwd, args):
    """`iss8051 debug --sdcdb-server ARGS`, and the line it prints once it listens."""
    server = subprocess.Popen([iss, "debug", "--sdcdb-server"] + args, cwd=cwd, stderr=subprocess.PIPE, text=True)
    return server, server.stderr.readline()


def run_sdcdb(args, cwd, commands, shim, timeout):
    """sdcdb's stdout and stderr together (it reports breakpoints on stderr)."""
    env = dict(os.environ, LD_PRELOAD=shim)
    r = subprocess.run(["sdcdb"] + args, cwd=cwd, input=commands, capture_output=True, text=True, env=env,
                       timeout=timeout)
    return r.stdout + r.stderr


class Checks:
    def __init__(self):
        self.failures = []

    def __call__(self, cond, what):
        print(("ok   " if cond else "FAIL ") + what)
        if not cond:
            self.failures.append(what)

    def server_ended(self, server):
        server.wait(timeout=10)
        self(server.returncode == 0, f"the server ends with the session (status {server.returncode})")

    def status(self):
        print(f"{len(self.failures)} failures")
        return 1 if self.failures else 0


def stop(server, d):
    if server and server.poll() is None:
        server.kill()
    shutil.rmtree(d, ignore_errors=True)
