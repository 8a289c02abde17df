"""A plug-in that misbehaves on purpose, for the harness's failure tests (stdlib only).

    misbehave.py NAME MODE STEP [PIDFILE]

Serves an estimate equal to the reading (no covariance) until step STEP, then, by MODE:
crash (exit 3 after a line on stderr), garbage (text on stdout), short (a reply too short,
then exit), hang (sleep forever), fail (report a filter failure), print (a stray print,
which the helper-free protocol here sends to stdout: garbage). Writes its pid to PIDFILE.
"""

import os
import struct
import sys
import time

from frameloop import REPLY, send, serve

name, mode, at = sys.argv[1], sys.argv[2], int(sys.argv[3])
if len(sys.argv) > 4:
    with open(sys.argv[4], "a") as f:
        f.write(f"{os.getpid()}\n")


def step(run, k):
    if k >= at:
        if mode == "crash":
            print(f"{name}: something broke at step {k}", file=sys.stderr, flush=True)
            sys.exit(3)
        if mode == "garbage":
            send(b"Welcome to my filter v0.1\n" * 20)
            return None
        if mode == "short":
            send(struct.pack("<3d", 0, 0, 0))
            sys.exit(0)
        if mode == "hang":
            time.sleep(3600)
        if mode == "fail":
            return REPLY.pack(2.0, *([0.0] * 22))
    return REPLY.pack(1.0, *run["x"], *([0.0] * 16), float("nan"), 0.0)


serve(name, step)
