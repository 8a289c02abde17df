"""FilterPy's UnscentedKalmanFilter in the arekf-bench loop, through the plug-in helper."""

import os
import sys

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "python"))

import arekf_bench_plugin as abp  # noqa: E402

if __name__ == "__main__":
    abp.serve(abp.FilterPyUKF, name="filterpy-ukf")
