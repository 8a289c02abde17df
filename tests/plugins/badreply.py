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

import sys
import time

from frameloop import REPLY, send, serve

name, mode = sys.argv[1], sys.argv[2]
at = int(sys.argv[3]) if len(sys.argv) > 3 else 1
only_seed = int(sys.argv[4]) if len(sys.argv) > 4 else None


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


def step(run, k):
    x = run["x"]
    p = eye(1e-3)
    status = 0.0
    armed = only_seed is None or int(run["cfg"]["seed"]) == only_seed
    if armed and k >= at:
        if mode == "crash":
            print(f"{name}: crashed at step {k}", file=sys.stderr, flush=True)
            sys.exit(3)
        if mode in ("short", "shortexit"):
            send(REPLY.pack(0.0, *x, *sum(p, []), float("nan"), 0.0)[:-8])
            if mode == "shortexit":
                sys.exit(0)
            time.sleep(3600)
        if mode == "status9":
            status = 9.0
        p = bad_p()
    return REPLY.pack(status, *x, *sum(p, []), float("nan"), 0.0)


serve(name, step)
