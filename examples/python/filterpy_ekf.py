"""FilterPy's ExtendedKalmanFilter in the arekf-bench loop, through the plug-in helper.

    arekf-bench run --scenario nominal --estimator ekf \
        --estimator "exec:.venv-test/bin/python examples/python/filterpy_ekf.py"
"""

import os
import sys

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "python"))

import arekf_bench_plugin as abp  # noqa: E402

if __name__ == "__main__":
    abp.serve(abp.FilterPyEKF, name="filterpy-ekf")
