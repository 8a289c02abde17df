"""Write an arekf-bench plug-in estimator in Python (standard library only).

    import arekf_bench.plugin as abp          # or, the old name: import arekf_bench_plugin as abp

    class MyFilter:
        def __init__(self, config): ...          # config: the run's init message, a dict
        def reset(self, x0, P0): ...             # lists: x0[4], P0[4][4]
        def predict(self, u, dt): ...            # u: [u1, u2] N m, held over dt s (or predict(self, u): dt = Ts)
        def update(self, y): ...                 # y: the reading (len m); not called on a dropout
        def estimate(self): return x, P          # x: 4 numbers; P: 4x4 or None (no covariance)

    abp.serve(MyFilter, name="myfilter")

Run it as ``arekf-bench run --estimator "exec:python3 myfilter.py"``, or pass the class itself to
``arekf_bench.run(estimators=["ekf", MyFilter])``, which serves it without a script of yours
(docs/python.md). ``serve`` speaks
versions 1 and 2 of the protocol of docs/plugin-protocol.md (the harness picks 2; version 2
carries each step's period, which ``replay`` of a log with irregular time needs). A
``predict(self, u, dt)`` gets each step's period dt in seconds; a ``predict(self, u)`` predicts
over Ts, and a step of another period is then a ``PluginError`` naming it. It keeps the protocol on private copies of stdin/stdout
and points file descriptor 1 at stderr, so a stray ``print`` lands on the terminal (prefixed
with the plug-in's name) instead of corrupting the stream. Raise ``FilterFailure`` (or let a
``LinAlgError``/``ArithmeticError`` escape) to report a numerical failure: the harness flags
that run diverged and goes on. Any other exception is a bug: the traceback goes to stderr and
the run is recorded as failed by the plug-in. So is a value of the wrong shape or type from
``estimate()``, ``diagnostics()`` or ``extras()`` (x not 4 numbers, P not 4 rows of 4): the
helper raises ``PluginError`` and ends the child, it never reports a bug as a failure.

Optional methods: ``extras() -> dict`` (any of d1_hat, d2_hat, m2_hat, mu1..mu8; the keys
after ``reset`` fix the layout for the run) and ``diagnostics() -> dict`` with ``nis`` (the
update's normalized innovation squared) and ``branch`` (0 none, 1 plain, 2 robust).
"""

import inspect
import json
import math
import numbers
import os
import random
import struct
import sys

__all__ = [
    "serve",
    "FilterFailure",
    "PluginError",
    "FilterPyEKF",
    "FilterPyUKF",
    "PROTOCOL_VERSION",
    "PROTOCOL_VERSIONS",
]

PROTOCOL_VERSIONS = (1, 2)
PROTOCOL_VERSION = PROTOCOL_VERSIONS[-1]
JOINTS = 2
# Step requests: version 1 kind, k, u1, u2, m, y1..y4; version 2 kind, k, dt, u1, u2, m, y1..y4.
_REQUESTS = {1: struct.Struct("<9d"), 2: struct.Struct("<10d")}
_STEP, _END = 1.0, 0.0
_OK, _NO_COV, _FAIL_COV, _FAIL_NUM = 0.0, 1.0, 2.0, 3.0


class FilterFailure(Exception):
    """Raised by a filter whose numerics failed (reported as a divergence, not a crash)."""


def _is_failure(exc):
    if isinstance(exc, (FilterFailure, ArithmeticError)):
        return _FAIL_NUM
    if type(exc).__name__ == "LinAlgError":
        return _FAIL_COV
    return None


def _protocol_streams():
    """Private binary copies of fd 0 and 1; fd 1 then points at stderr."""
    fin = os.fdopen(os.dup(0), "rb", buffering=1 << 16)
    fout = os.fdopen(os.dup(1), "wb", buffering=0)
    sys.stdout.flush()
    os.dup2(2, 1)
    sys.stdout = sys.stderr
    return fin, fout


def _reseed(seed):
    random.seed(seed)
    np = sys.modules.get("numpy")
    if np is not None:
        np.random.seed(seed % (2**32))


class PluginError(TypeError):
    """A plug-in returned something of the wrong shape or type: a bug, not a numerical failure.

    The helper lets it end the child with its traceback, and the harness records the run as
    failed by the plug-in (``diverged_reason = plugin``), never as a divergence.
    """


def _number(a, what):
    if isinstance(a, bool) or not isinstance(a, numbers.Real):
        raise PluginError(f"{what} holds {a!r} ({type(a).__name__}), not a number")
    return float(a)


def _vector(v, n, what):
    """The n numbers of v (a sequence or array; a column (n, 1) is flattened)."""
    out = [_number(a, what) for a in _flatten(v)]
    if len(out) != n:
        raise PluginError(f"{what} has {len(out)} numbers, expected {n}")
    return out


def _matrix(v, n, what):
    """The n*n numbers of v, row-major; v must be n rows of n numbers (a list or an array)."""
    if hasattr(v, "tolist"):
        v = v.tolist()
    if not isinstance(v, (list, tuple)) or len(v) != n:
        shape = f"{len(v)} rows" if isinstance(v, (list, tuple)) else type(v).__name__
        raise PluginError(f"{what} is {shape}, expected {n} rows of {n} numbers")
    out = []
    for i, row in enumerate(v):
        if not isinstance(row, (list, tuple)) or len(row) != n:
            got = f"{len(row)} numbers" if isinstance(row, (list, tuple)) else repr(row)
            raise PluginError(f"{what}: row {i} is {got}, expected {n} numbers")
        out.extend(_number(a, what) for a in row)
    return out


def _flatten(v):
    if hasattr(v, "tolist"):
        v = v.tolist()
    if isinstance(v, (list, tuple)):
        for a in v:
            yield from _flatten(a)
    else:
        yield v


def _takes_period(predict):
    """Whether ``predict`` accepts ``(u, dt)`` (else it is ``predict(u)``, over Ts)."""
    try:
        inspect.signature(predict).bind([0.0, 0.0], 0.0)
    except TypeError:
        return False
    except ValueError:  # no signature (a builtin): call it as documented, with dt
        return True
    return True


def serve(factory, name, stdin=None, stdout=None, versions=PROTOCOL_VERSIONS):
    """Serves filters made by ``factory(config)`` until the harness closes stdin, offering
    protocol ``versions`` in the hello (default both; ``(1,)`` to test as a version 1 plug-in)."""
    if stdin is None:
        stdin, stdout = _protocol_streams()
    stdout.write((json.dumps({"protocol": list(versions), "name": name}) + "\n").encode())
    stdout.flush()
    while True:
        line = stdin.readline()
        if not line:
            return
        config = json.loads(line)
        _reseed(int(config.get("seed", 0)))
        version = int(config.get("protocol", 1))
        if version not in versions:
            raise PluginError(f"init for protocol version {version}; this plug-in offered {list(versions)}")
        if version >= 2 and int(config.get("joints", JOINTS)) != JOINTS:
            raise PluginError(f"init for an arm of {config['joints']} joints; this helper serves {JOINTS}")
        request = _REQUESTS[version]
        req = bytearray(request.size)
        view = memoryview(req)
        ts = float(config["ts"])
        try:
            filt = factory(config)
            with_dt = _takes_period(filt.predict)
            filt.reset(list(config["x0"]), [list(r) for r in config["p0"]])
            extras = dict(filt.extras()) if hasattr(filt, "extras") else {}
        except Exception as exc:  # a configuration the filter refuses
            stdout.write((json.dumps({"ok": False, "error": f"{type(exc).__name__}: {exc}"}) + "\n").encode())
            stdout.flush()
            continue
        names = list(extras)
        reply = struct.Struct(f"<{23 + len(names)}d")
        stdout.write((json.dumps({"ok": True, "extras": names}) + "\n").encode())
        stdout.flush()
        failed = False
        while True:
            got = stdin.readinto(view)
            if not got:
                return
            while got < len(req):
                more = stdin.readinto(view[got:])
                if not more:
                    return
                got += more
            if version >= 2:
                kind, k, dt, u1, u2, m, y1, y2, y3, y4 = request.unpack(req)
            else:
                kind, k, u1, u2, m, y1, y2, y3, y4 = request.unpack(req)
                dt = ts
            if kind == _END:
                break
            m = int(m)
            status, x, p, nis, branch = _FAIL_NUM, [0.0] * 4, [0.0] * 16, math.nan, 0.0
            vals = [math.nan] * len(names)
            if not failed:
                try:
                    if with_dt:
                        filt.predict([u1, u2], dt)
                    elif dt == ts:
                        filt.predict([u1, u2])
                    else:
                        raise PluginError(
                            f"step {int(k)}: a period of {dt!r} s, but predict(self, u) predicts over "
                            f"Ts = {ts!r} s only: define predict(self, u, dt) to take each step's period"
                        )
                    if m > 0:
                        filt.update([y1, y2, y3, y4][:m])
                    xe, pe = filt.estimate()
                    x = _vector(xe, 4, "estimate()'s x")
                    if pe is None:
                        status = _NO_COV
                    else:
                        p = _matrix(pe, 4, "estimate()'s P")
                        status = _OK
                    if not all(math.isfinite(v) for v in x + p):
                        status = _FAIL_NUM
                    if hasattr(filt, "diagnostics"):
                        d = filt.diagnostics() or {}
                        nis = _number(d.get("nis", math.nan), "diagnostics()['nis']")
                        branch = _number(d.get("branch", 0), "diagnostics()['branch']")
                    if names:
                        e = filt.extras()
                        vals = [_number(e.get(n, math.nan), f"extras()['{n}']") for n in names]
                except Exception as exc:
                    code = _is_failure(exc)
                    if code is None:
                        raise
                    print(f"filter failure: {type(exc).__name__}: {exc}", file=sys.stderr)
                    status = code
            failed = failed or status >= _FAIL_COV
            stdout.write(reply.pack(status, *x, *p, nis, branch, *vals))


class FilterPyEKF:
    """Adapter: FilterPy's ``ExtendedKalmanFilter`` on the arm model of the config.

    ``make(config)`` may be passed to tweak the filter (default: the arm's Q and R, the
    measurement model of the sensor). FilterPy keeps x as an (n, 1) column and does not
    reshape z (rlabbe/filterpy#235): the adapter does the reshaping.
    """

    def __init__(self, config):
        import numpy as np
        from filterpy.kalman import ExtendedKalmanFilter
        from arekf_bench.arm import ArmModel

        self.np = np
        self.arm = ArmModel(config)
        m = self.arm.m
        self.kf = ExtendedKalmanFilter(dim_x=4, dim_z=m)
        self.kf.Q = np.diag(config["q"])
        self.kf.R = np.diag(config["r"][:m])
        self.H = self.arm.H

    def reset(self, x0, P0):
        np = self.np
        self.kf.x = np.array(x0, dtype=float).reshape(4, 1)
        self.kf.P = np.array(P0, dtype=float)

    def predict(self, u, dt=None):
        x = self.kf.x[:, 0]
        xn, F = self.arm.propagate(x, u, dt)
        self.kf.F = F
        self.kf.x = xn.reshape(4, 1)
        self.kf.P = F @ self.kf.P @ F.T + self.arm.process_noise(self.kf.Q, dt)
        # FilterPy's own predict_x would call f without u; this is its predict() with our f.
        self.kf.x_prior = self.kf.x.copy()
        self.kf.P_prior = self.kf.P.copy()

    def update(self, y):
        np = self.np
        H = self.H
        self.kf.update(np.array(y, dtype=float).reshape(-1, 1), lambda x: H, lambda x: H @ x)

    def estimate(self):
        return self.kf.x[:, 0], self.kf.P

    def diagnostics(self):
        y, S = self.kf.y, self.kf.S
        return {"nis": float((y.T @ self.np.linalg.solve(S, y)).item())}


class FilterPyUKF:
    """Adapter: FilterPy's ``UnscentedKalmanFilter`` (Merwe sigma points) on the arm model."""

    def __init__(self, config, alpha=1e-3, beta=2.0, kappa=0.0):
        import numpy as np
        from filterpy.kalman import MerweScaledSigmaPoints, UnscentedKalmanFilter
        from arekf_bench.arm import ArmModel

        self.np = np
        self.arm = ArmModel(config)
        m = self.arm.m
        t = config.get("tuning", {})
        pts = MerweScaledSigmaPoints(4, alpha=t.get("alpha", alpha), beta=t.get("beta", beta), kappa=t.get("kappa", kappa))
        arm = self.arm
        self.kf = UnscentedKalmanFilter(
            dim_x=4, dim_z=m, dt=config["ts"], fx=lambda x, dt, u: arm.step(x, u, dt), hx=lambda x: x[:m], points=pts
        )
        self.q = np.diag(config["q"])
        self.kf.Q = self.q
        self.kf.R = np.diag(config["r"][:m])

    def reset(self, x0, P0):
        np = self.np
        self.kf.x = np.array(x0, dtype=float)
        self.kf.P = np.array(P0, dtype=float)

    def predict(self, u, dt=None):
        dt = self.arm.ts if dt is None else dt
        self.kf.Q = self.arm.process_noise(self.q, dt)
        self.kf.predict(dt=dt, u=self.np.array(u))

    def update(self, y):
        self.kf.update(self.np.array(y, dtype=float))

    def estimate(self):
        return self.kf.x, self.kf.P

    def diagnostics(self):
        y, S = self.kf.y, self.kf.S
        return {"nis": float(y @ self.np.linalg.solve(S, y))}
