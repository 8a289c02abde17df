"""A plug-in written with the Python helper that holds the reading as its estimate, for the
harness's tests of the step period (protocol version 2's dt).

    periods.py NAME MODE

MODE:
  dt      predict(self, u, dt): records each step's period; the estimate's q̇1 is the last dt
  ts      predict(self, u): the helper calls it only for steps of period Ts
  v1      predict(self, u, dt), but the helper offers protocol version 1 only
"""

import os
import sys

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "python"))
import arekf_bench_plugin as abp  # noqa: E402

name, mode = sys.argv[1], sys.argv[2]


class WithPeriod:
    def __init__(self, config):
        self.dt = config["ts"]

    def reset(self, x0, P0):
        self.x = list(x0)

    def predict(self, u, dt):
        self.dt = dt

    def update(self, y):
        self.x[: len(y)] = y

    def estimate(self):
        return [self.x[0], self.x[1], self.dt, 0.0], None


class TsOnly(WithPeriod):
    def predict(self, u):
        pass


if __name__ == "__main__":
    abp.serve(TsOnly if mode == "ts" else WithPeriod, name=name, versions=(1,) if mode == "v1" else (1, 2))
