"""The old name of ``arekf_bench.arm`` (the arm model in numpy), kept so that existing code runs
unchanged: ``import arekf_bench_arm`` gives the very module ``arekf_bench.arm``.
"""

import sys

import arekf_bench.arm as _arm

sys.modules[__name__] = _arm
