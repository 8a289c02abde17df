"""arekf-bench from Python: the benchmark harness's commands as functions.

    import arekf_bench

    r = arekf_bench.run(scenario="nominal", estimators=["ekf", "arekf"], seeds=5)
    r.summary[0]["est_rmse_q1"]           # one row per run, a dict per row
    r.aggregate.to_pandas()               # a DataFrame (pip install 'arekf-bench[pandas]')

    board = arekf_bench.suite(quick=True).leaderboard
    assert arekf_bench.check().ok

``run``, ``sweep``, ``suite``, ``replay`` and ``check`` take the command line's options as
keyword arguments (``set={"plant.m2": 1.5}``, ``grid={"plant.m2": [1, 2]}``; ``out=None`` is a
new temporary folder, named by the result's ``out``). Each runs the ``arekf-bench`` binary in a
process of its own, so ``import mujoco`` in this process, the GIL and MuJoCo's process-wide
callbacks cannot interfere. Bad input raises :class:`HarnessError` with the harness's one-line
error. An estimator may be a Python class (``estimators=["ekf", MyFilter]``), served in a
child process over the plug-in protocol (:mod:`arekf_bench.plugin`). Reference:
docs/python.md.
"""

from pathlib import Path as _Path

from ._api import (
    CheckResult,
    HarnessError,
    PluginFailureWarning,
    Result,
    Rows,
    binary,
    check,
    replay,
    run,
    suite,
    sweep,
)


def _version() -> str:
    """The crate's version: written into the wheel by scripts/wheel from Cargo.toml; in a clone,
    read from its Cargo.toml; else the installed distribution's."""
    try:
        from ._version import version

        return version
    except ImportError:
        pass
    cargo = _Path(__file__).resolve().parent.parent.parent / "Cargo.toml"
    if cargo.is_file():
        in_package = False
        for line in cargo.read_text(encoding="utf-8").splitlines():
            line = line.strip()
            if line.startswith("["):
                in_package = line == "[package]"
            elif in_package and line.startswith("version") and "=" in line:
                return line.split("=", 1)[1].strip().strip('"')
    from importlib.metadata import version as _dist_version

    return _dist_version("arekf-bench")


__version__: str = _version()

__all__ = [
    "run",
    "sweep",
    "suite",
    "check",
    "replay",
    "binary",
    "Result",
    "CheckResult",
    "Rows",
    "HarnessError",
    "PluginFailureWarning",
    "__version__",
]
