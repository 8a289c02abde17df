"""The old name of ``arekf_bench.plugin``, kept so that existing plug-ins run unchanged.

``import arekf_bench_plugin`` gives the very module ``arekf_bench.plugin`` (one module object,
so ``FilterFailure`` raised under either name is the same class).
"""

import sys

import arekf_bench.plugin as _plugin

sys.modules[__name__] = _plugin
