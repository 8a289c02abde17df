"""A plug-in whose replies are wrong in one way on purpose, for the harness's tests (stdlib only).

    badreply.py NAME MODE [STEP [SEED]]

Estimates the reading (full measurement) with a covariance P = 1e-3 I (status 0). From step
STEP on (default 1), and only in the run of seed SEED if given, it replies by MODE:

  good        keep replying the valid P (never wrong)
  roundoff    P with an asymmetry of 1e-16 of its largest entry (round-off: accepted)
  negdiag     P = diag(1e-3, -1e-3, 1e-3, 1e-3)
  indefinite  positive diagonal, not positive definite (P[0][1] = P[1][0] = 2e-3)
  asym        P[0][1] = 5e-4, P[1][0] = 0: its lower triangle alone is positive definite
  crash       exit 3 after a line on stderr
  short       a reply 8 bytes short, then stay alive waiting for the next request
  shortexit   a reply 8 bytes short, then exit 0
  status9     a well-sized reply with status 9
"""

import json
import struct
import sys
import time

name, mode = sys.argv[1], sys.argv[2]
at = int(sys.argv[3]) if len(sys.argv) > 3 else 1
only_seed = int(sys.argv[4]) if len(sys.argv) > 4 else None
out = sys.stdout.buffer
inp = sys.stdin.buffer
out.write((json.dumps({"protocol": [1], "name": name}) + "\n").encode())
out.flush()
reply = struct.Struct("<23d")


def eye(v):
    return [[v if i == j else 0.0 for j in range(4)] for i in range(4)]


def bad_p():
    p = eye(1e-3)
    if mode == "roundoff":
        p[0][1] = 1e-3 * 1e-16
    elif mode == "negdiag":
        p[1][1] = -1e-3
    elif mode == "indefinite":
        p[0][1] = p[1][0] = 2e-3
    elif mode == "asym":
        p[0][1] = 5e-4
    return p


while True:
    line = inp.readline()
    if not line:
        sys.exit(0)
    cfg = json.loads(line)
    armed = only_seed is None or int(cfg["seed"]) == only_seed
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
        p = eye(1e-3)
        status = 0.0
        if armed and int(k) >= at:
            if mode == "crash":
                print(f"{name}: crashed at step {int(k)}", file=sys.stderr, flush=True)
                sys.exit(3)
            if mode in ("short", "shortexit"):
                out.write(reply.pack(0.0, *x, *sum(p, []), float("nan"), 0.0)[:-8])
                out.flush()
                if mode == "shortexit":
                    sys.exit(0)
                time.sleep(3600)
            if mode == "status9":
                status = 9.0
            p = bad_p()
        out.write(reply.pack(status, *x, *sum(p, []), float("nan"), 0.0))
        out.flush()
