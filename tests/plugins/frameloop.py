"""The frame loop of the helper-free test plug-ins (badreply.py, misbehave.py): protocol 1 of
docs/plugin-protocol.md on stdin and stdout, standard library only, so that each plug-in keeps
only what it does wrong. Imported from the plug-in's own folder (Python puts a script's folder
first on its path).
"""

import json
import struct
import sys

REPLY = struct.Struct("<23d")
REQUEST = struct.Struct("<9d")
out = sys.stdout.buffer
inp = sys.stdin.buffer


def send(data):
    """Writes `data` to the harness at once."""
    out.write(data)
    out.flush()


def serve(name, step):
    """Shakes hands as `name`, then serves runs until stdin closes (exit 0).

    Per run, `run["cfg"]` is the init message and `run["x"]` starts at its `x0`; a full reading
    (m = 4) replaces it. Per step request, `step(run, k)` returns the reply's bytes, or None to
    send nothing.
    """
    send((json.dumps({"protocol": [1], "name": name}) + "\n").encode())
    while True:
        line = inp.readline()
        if not line:
            sys.exit(0)
        cfg = json.loads(line)
        run = {"cfg": cfg, "x": list(cfg["x0"])}
        send(b'{"ok": true, "extras": []}\n')
        while True:
            req = inp.read(REQUEST.size)
            if len(req) < REQUEST.size:
                sys.exit(0)
            kind, k, _u1, _u2, m, *y = REQUEST.unpack(req)
            if kind == 0.0:
                break
            if int(m) == 4:
                run["x"] = y
            data = step(run, int(k))
            if data is not None:
                send(data)
