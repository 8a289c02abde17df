"""A plug-in that misbehaves on purpose, for the harness's failure tests (stdlib only).

    misbehave.py NAME MODE STEP [PIDFILE]

Serves an estimate equal to the reading (no covariance) until step STEP, then, by MODE:
crash (exit 3 after a line on stderr), garbage (text on stdout), short (a reply too short,
then exit), hang (sleep forever), fail (report a filter failure), print (a stray print,
which the helper-free protocol here sends to stdout: garbage). Writes its pid to PIDFILE.
"""

import json
import os
import struct
import sys
import time

name, mode, at = sys.argv[1], sys.argv[2], int(sys.argv[3])
if len(sys.argv) > 4:
    with open(sys.argv[4], "a") as f:
        f.write(f"{os.getpid()}\n")
out = sys.stdout.buffer
inp = sys.stdin.buffer
out.write((json.dumps({"protocol": [1], "name": name}) + "\n").encode())
out.flush()
reply = struct.Struct("<23d")
while True:
    line = inp.readline()
    if not line:
        sys.exit(0)
    cfg = json.loads(line)
    x = list(cfg["x0"])
    out.write(b'{"ok": true, "extras": []}\n')
    out.flush()
    while True:
        req = inp.read(72)
        if len(req) < 72:
            sys.exit(0)
        kind, k, u1, u2, m, *y = struct.unpack("<9d", req)
        if kind == 0.0:
            break
        if int(m) == 4:
            x = y
        if int(k) >= at:
            if mode == "crash":
                print(f"{name}: something broke at step {int(k)}", file=sys.stderr, flush=True)
                sys.exit(3)
            if mode == "garbage":
                out.write(b"Welcome to my filter v0.1\n" * 20)
                out.flush()
                continue
            if mode == "short":
                out.write(struct.pack("<3d", 0, 0, 0))
                out.flush()
                sys.exit(0)
            if mode == "hang":
                time.sleep(3600)
            if mode == "fail":
                out.write(reply.pack(2.0, *([0.0] * 22)))
                out.flush()
                continue
        out.write(reply.pack(1.0, *x, *([0.0] * 16), float("nan"), 0.0))
        out.flush()
