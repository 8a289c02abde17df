"""A plug-in written with the Python helper whose estimate() has a bug, for the harness's tests.

    wrongshape.py NAME MODE STEP

Until step STEP it returns the reading with P = 1e-3 I; from then on, by MODE:
  three   3 numbers and a 3x3 P (a filter written for another state)
  p3x3    4 numbers and a 3x3 P
  text    a string where a number should be
  fail    raises FilterFailure (a genuine numerical failure, for contrast)
"""

import os
import sys

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "python"))
import arekf_bench_plugin as abp  # noqa: E402

name, mode, at = sys.argv[1], sys.argv[2], int(sys.argv[3])


class Filter:
    def __init__(self, config):
        self.k = 0

    def reset(self, x0, P0):
        self.x = list(x0)

    def predict(self, u):
        self.k += 1

    def update(self, y):
        if len(y) == 4:
            self.x = list(y)

    def estimate(self):
        p = [[1e-3 if i == j else 0.0 for j in range(4)] for i in range(4)]
        if self.k < at:
            return self.x, p
        if mode == "three":
            return self.x[:3], [row[:3] for row in p[:3]]
        if mode == "p3x3":
            return self.x, [row[:3] for row in p[:3]]
        if mode == "text":
            return [self.x[0], "0.0", self.x[2], self.x[3]], p
        if mode == "fail":
            raise abp.FilterFailure("innovation covariance singular")
        return self.x, p


abp.serve(Filter, name=name)
