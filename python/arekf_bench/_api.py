"""The harness from Python: each function runs the ``arekf-bench`` binary in a process of its own
and returns what it wrote, read back (docs/python.md)."""

from __future__ import annotations

import csv
import importlib
import json
import math
import numbers
import os
import shlex
import signal
import site
import subprocess
import sys
import tempfile
import threading
import warnings
from pathlib import Path
from typing import Any, Dict, Iterable, List, Mapping, Optional, Sequence, Tuple, Union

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
]

PathLike = Union[str, "os.PathLike[str]"]
#: An estimator: a built-in name (``"ekf"``), ``"exec:COMMAND"``, ``"module:Class"`` or a class.
EstimatorSpec = Union[str, type]
#: ``plugin_timeout=``: one limit for both, or (start-up and configuration, each step), s.
Timeout = Union[float, Tuple[float, float]]

_PACKAGE = Path(__file__).resolve().parent
_CLONE = _PACKAGE.parent.parent


class HarnessError(RuntimeError):
    """The harness refused the command (exit status 2, bad input) or ended abnormally.

    ``str(error)`` and ``message`` are the harness's one-line error (without ``error:``);
    ``command`` is the argument list run, ``returncode`` its exit status, ``stderr`` all it
    wrote there.
    """

    def __init__(self, message: str, command: Sequence[str], returncode: int, stderr: str) -> None:
        super().__init__(message)
        self.message = message
        self.command = list(command)
        self.returncode = returncode
        self.stderr = stderr


class PluginFailureWarning(UserWarning):
    """Some runs were failed by a plug-in (``diverged_reason = plugin``): the harness exited 1,
    wrote every file, and the result lists those runs in ``plugin_failures``."""


def binary() -> Path:
    """The ``arekf-bench`` executable the functions run.

    In order: ``$AREKF_BENCH_BINARY``; the one the wheel ships inside this package (next to
    ``libmujoco.so.3.17.0``); in a clone (``python/`` on the path, or ``pip install -e
    ./python``), the clone's release build ``target/release/arekf-bench``.
    """
    env = os.environ.get("AREKF_BENCH_BINARY")
    if env:
        path = Path(env)
        if not path.is_file():
            raise FileNotFoundError(f"AREKF_BENCH_BINARY={env}: no such file")
        return path
    for path in (_PACKAGE / "arekf-bench", _CLONE / "target" / "release" / "arekf-bench"):
        if path.is_file():
            return path
    raise FileNotFoundError(
        "no arekf-bench binary: install the wheel (scripts/wheel builds it), build the clone "
        "(cargo build --release) or set AREKF_BENCH_BINARY to an arekf-bench executable"
    )


# ---- Tables -------------------------------------------------------------------------------


class Rows(List[Dict[str, Any]]):
    """The rows of one CSV file the harness wrote, each a dict keyed by column name.

    Values are typed by column: a column whose fields are all numbers holds ``int`` and
    ``float`` (the file's shortest round-trip floats read back to the same bits; an empty field
    is ``nan``, as docs/outputs.md defines it); any other column holds ``str``, an empty field
    ``None``. ``columns`` keeps the file's column order; ``path`` is the file (``None`` when the
    command wrote none).
    """

    def __init__(self, rows: Iterable[Dict[str, Any]] = (), columns: Sequence[str] = (), path: Optional[Path] = None):
        super().__init__(rows)
        self.columns: List[str] = list(columns)
        self.path = path

    @classmethod
    def read(cls, path: Path) -> "Rows":
        """The rows of ``path``; no rows when the file does not exist."""
        if not path.is_file():
            return cls(path=None)
        with open(path, newline="", encoding="utf-8") as f:
            reader = csv.reader(f)
            header = next(reader, [])
            raw = list(reader)
        kinds = [_column_kind([r[i] for r in raw if i < len(r)]) for i in range(len(header))]
        rows = []
        for r in raw:
            rows.append({h: _typed(r[i] if i < len(r) else "", kinds[i]) for i, h in enumerate(header)})
        return cls(rows, header, path)

    def to_pandas(self) -> Any:
        """These rows as a ``pandas.DataFrame`` (pandas: ``pip install 'arekf-bench[pandas]'``)."""
        try:
            import pandas as pd
        except ImportError as exc:
            raise ImportError("to_pandas() needs pandas: pip install 'arekf-bench[pandas]'") from exc
        return pd.DataFrame.from_records(list(self), columns=self.columns)


def _number(text: str) -> Union[int, float, None]:
    try:
        return int(text)
    except ValueError:
        pass
    try:
        return float(text)
    except ValueError:
        return None


def _column_kind(values: Sequence[str]) -> str:
    filled = [v for v in values if v != ""]
    if filled and all(_number(v) is not None for v in filled):
        return "number"
    return "text"


def _typed(text: str, kind: str) -> Any:
    if kind == "number":
        return math.nan if text == "" else _number(text)
    return None if text == "" else text


# ---- Results ------------------------------------------------------------------------------


class Result:
    """What ``run``, ``sweep``, ``suite`` or ``replay`` wrote into ``out``, read back.

    Tables are read when first used, as :class:`Rows` (lists of dicts; ``.to_pandas()`` for a
    DataFrame): ``summary`` (one row per run), ``aggregate`` (per cell, estimator and metric),
    ``paired`` (``run`` and ``sweep``), ``timing``, ``leaderboard`` (the suite's
    ``leaderboard.csv``); ``manifest`` is ``manifest.json`` as a dict. A table the command does
    not write is empty. ``report`` is what the command printed (the tables of the terminal).
    ``plugin_failures`` are the summary rows of runs a plug-in failed (``diverged_reason =
    plugin``); ``ok`` is true when there are none.
    """

    def __init__(self, out: Path, command: Sequence[str], returncode: int, report: str, stderr: str) -> None:
        self.out = out
        self.command = list(command)
        self.returncode = returncode
        self.report = report
        self.stderr = stderr
        self._tables: Dict[str, Rows] = {}
        self._manifest: Optional[Dict[str, Any]] = None

    def _table(self, name: str) -> Rows:
        if name not in self._tables:
            self._tables[name] = Rows.read(self.out / f"{name}.csv")
        return self._tables[name]

    @property
    def summary(self) -> Rows:
        """``summary.csv``: one row per run (docs/outputs.md)."""
        return self._table("summary")

    @property
    def aggregate(self) -> Rows:
        """``aggregate.csv``: per cell, estimator and metric, n, mean, std and the 95% CI."""
        return self._table("aggregate")

    @property
    def paired(self) -> Rows:
        """``paired.csv`` (``run`` and ``sweep``): each estimator against each other, seed by seed."""
        return self._table("paired")

    @property
    def timing(self) -> Rows:
        """``timing.csv``: per run, wall time and the filter's own time."""
        return self._table("timing")

    @property
    def leaderboard(self) -> Rows:
        """``leaderboard.csv`` (``suite``): one row per estimator in board order (docs/suite.md)."""
        return self._table("leaderboard")

    @property
    def manifest(self) -> Dict[str, Any]:
        """``manifest.json``: everything the numbers depend on (``{}`` if absent)."""
        if self._manifest is None:
            path = self.out / "manifest.json"
            self._manifest = json.loads(path.read_text(encoding="utf-8")) if path.is_file() else {}
        return self._manifest

    @property
    def plugin_failures(self) -> Rows:
        """The summary rows of the runs a plug-in failed (``diverged_reason == "plugin"``)."""
        s = self.summary
        return Rows((r for r in s if r.get("diverged_reason") == "plugin"), s.columns, s.path)

    @property
    def ok(self) -> bool:
        """No run was failed by a plug-in."""
        return self.returncode == 0 and not self.plugin_failures

    def to_pandas(self) -> Dict[str, Any]:
        """Every table the command wrote, by name (``"summary"``, ...), as DataFrames."""
        names = ("summary", "aggregate", "paired", "timing", "leaderboard")
        return {n: self._table(n).to_pandas() for n in names if (self.out / f"{n}.csv").is_file()}

    def __repr__(self) -> str:
        return f"<arekf_bench.Result {self.command[1] if len(self.command) > 1 else ''} in {self.out}>"


class CheckResult:
    """``check``'s report (its ``--format json``, docs/check.md), read back.

    ``ok`` is false when a quantity is beyond its tolerance (exit status 1); ``report`` is the
    whole JSON report as a dict and ``cases`` its list of cases (``conventions``,
    ``mass_matrix``, ``bias``, ``qacc``, ``trajectory``), each with ``ok``, and for the numeric
    ones ``max_abs_deviation``, ``tolerance``, ``unit`` and ``largest_at``.
    """

    def __init__(self, report: Dict[str, Any], command: Sequence[str], returncode: int, stderr: str) -> None:
        self.report = report
        self.command = list(command)
        self.returncode = returncode
        self.stderr = stderr
        self.ok: bool = returncode == 0

    @property
    def cases(self) -> Rows:
        """The report's cases, one dict each."""
        cases = self.report.get("cases", [])
        columns = list(dict.fromkeys(k for c in cases for k in c))
        return Rows(cases, columns)

    @property
    def failures(self) -> List[Dict[str, Any]]:
        """The cases beyond tolerance."""
        return [c for c in self.cases if not c.get("ok")]

    def to_pandas(self) -> Any:
        """The cases as a DataFrame (pandas: ``pip install 'arekf-bench[pandas]'``)."""
        return self.cases.to_pandas()

    def __repr__(self) -> str:
        return f"<arekf_bench.CheckResult ok={self.ok} {self.report.get('model', '')}>"


# ---- Arguments ----------------------------------------------------------------------------


def _toml(value: Any) -> str:
    """A Python value as the TOML of ``--set KEY=VALUE`` and ``--grid`` values."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, numbers.Integral):
        return str(int(value))
    if isinstance(value, numbers.Real):
        return repr(float(value))
    if isinstance(value, (str, os.PathLike)):
        return json.dumps(os.fspath(value))
    if hasattr(value, "tolist"):
        return _toml(value.tolist())
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml(v) for v in value) + "]"
    raise TypeError(f"{value!r} ({type(value).__name__}) is no scenario value: use a number, bool, str or list")


def _pairs(flag: str, mapping: Optional[Mapping[str, Any]]) -> List[str]:
    args: List[str] = []
    for key, value in (mapping or {}).items():
        args += [flag, f"{key}={_toml(value)}"]
    return args


def _grid(grid: Mapping[str, Any]) -> List[str]:
    args: List[str] = []
    for key, values in grid.items():
        if isinstance(values, (str, bytes)) or not isinstance(values, Iterable):
            raise TypeError(f"grid[{key!r}] is {values!r}: a grid axis is a list of values")
        args += ["--grid", f"{key}=" + ",".join(_toml(v) for v in values)]
    return args


def _timeout(t: Optional[Timeout]) -> List[str]:
    if t is None:
        return []
    if isinstance(t, (tuple, list)):
        return ["--plugin-timeout", ",".join(repr(float(v)) for v in t)]
    return ["--plugin-timeout", repr(float(t))]


def _opt(flag: str, value: Any) -> List[str]:
    return [] if value is None else [flag, os.fspath(value) if isinstance(value, os.PathLike) else str(value)]


def _flag(flag: str, on: bool) -> List[str]:
    return [flag] if on else []


def _many(flag: str, values: Union[None, str, Sequence[str]]) -> List[str]:
    if values is None:
        return []
    if isinstance(values, str):
        values = [values]
    return [a for v in values for a in (flag, str(v))]


def _site_dirs() -> List[Path]:
    dirs = list(site.getsitepackages()) if hasattr(site, "getsitepackages") else []
    if site.ENABLE_USER_SITE:
        dirs.append(site.getusersitepackages())
    return [Path(d).resolve() for d in dirs]


def _import_root(module: Any) -> Optional[Path]:
    """The sys.path entry ``module`` was imported from (None without a file)."""
    file = getattr(module, "__file__", None)
    if not file:
        return None
    root = Path(os.path.abspath(file)).parent
    depth = module.__name__.count(".") + (1 if Path(file).name == "__init__.py" else 0)
    for _ in range(depth):
        root = root.parent
    return root


def _python_estimator(obj: Any, path: List[str]) -> str:
    """The ``exec:`` command that serves the class ``obj`` (or ``"module:Class"``) in a child
    process, importing it by module path; adds the folder it is imported from to ``path``."""
    if isinstance(obj, str):
        module_name, _, qualname = obj.partition(":")
        if not module_name or not qualname:
            raise ValueError(f"estimator {obj!r}: a Python estimator is given as 'module:Class'")
        if module_name == "__main__":
            raise ValueError(_MAIN_REFUSAL.format(what=repr(obj), name=qualname))
        module = importlib.import_module(module_name)
        cls: Any = module
        for part in qualname.split("."):
            cls = getattr(cls, part, None)
            if cls is None:
                raise ValueError(f"estimator {obj!r}: module {module_name} has no {qualname}")
    else:
        cls = obj
        module_name, qualname = cls.__module__, cls.__qualname__
        if module_name == "__main__":
            raise ValueError(_MAIN_REFUSAL.format(what=f"class {qualname}", name=qualname))
        if "<locals>" in qualname:
            raise ValueError(
                f"estimator class {qualname} is defined inside a function: the plug-in child imports "
                "it by module path, so define it at the top level of a module"
            )
        module = sys.modules.get(module_name) or importlib.import_module(module_name)
    if not isinstance(cls, type):
        raise TypeError(f"estimator {module_name}:{qualname} is {type(cls).__name__}, not a class")
    root = _import_root(module)
    if root is None:
        raise ValueError(f"estimator {module_name}:{qualname}: module {module_name} has no file to import it from")
    # The child's interpreter finds its site-packages itself; any other folder (the user's
    # module's, this package's in a clone) goes on its PYTHONPATH.
    site_dirs = _site_dirs()
    for folder in (root, _PACKAGE.parent):
        if folder.resolve() not in site_dirs and str(folder) not in path:
            path.append(str(folder))
    target = f"{module_name}:{qualname}"
    return "exec:" + " ".join(shlex.quote(w) for w in (sys.executable, "-m", "arekf_bench._serve", target))


_MAIN_REFUSAL = (
    "estimator {what} is defined in __main__ (a script or a notebook cell), which the plug-in child "
    "cannot import: move it into a module next to the notebook (e.g. myfilter.py) and pass it "
    "(from myfilter import {name}; estimators=[{name}]), or pass \"myfilter:{name}\""
)


def _estimators(estimators: Union[None, EstimatorSpec, Sequence[EstimatorSpec]], path: List[str]) -> List[str]:
    if estimators is None:
        return []
    if isinstance(estimators, (str, type)):
        estimators = [estimators]
    args: List[str] = []
    for e in estimators:
        if isinstance(e, type):
            spec = _python_estimator(e, path)
        elif isinstance(e, str) and ":" in e and not e.startswith("exec:"):
            spec = _python_estimator(e, path)
        elif isinstance(e, str):
            spec = e
        else:
            raise TypeError(f"estimator {e!r}: give a name, 'exec:COMMAND', 'module:Class' or a class")
        args += ["--estimator", spec]
    return args


def _out(out: Optional[PathLike], command: str) -> Path:
    if out is None:
        return Path(tempfile.mkdtemp(prefix=f"arekf-bench-{command}-"))
    return Path(out)


# ---- Running ------------------------------------------------------------------------------


def _pump(stream: Any, sink: List[bytes], echo: Optional[Any]) -> None:
    for chunk in iter(lambda: stream.read1(1 << 16) if hasattr(stream, "read1") else stream.read(1 << 16), b""):
        sink.append(chunk)
        if echo is not None:
            try:
                echo.write(chunk.decode("utf-8", "replace"))
                echo.flush()
            except (OSError, ValueError):
                pass


def _error_line(stderr: str) -> str:
    lines = [line.strip() for line in stderr.splitlines() if line.strip()]
    for line in reversed(lines):
        if line.startswith("error:"):
            return line[len("error:") :].strip()
    return lines[-1] if lines else "no message"


def _execute(args: List[str], path: List[str], echo: bool) -> Tuple[List[str], int, str, str]:
    """Runs the binary with ``args``; returns (command, exit status, stdout, stderr). The
    harness's stderr is copied to ``sys.stderr`` as it comes when ``echo``. A
    KeyboardInterrupt is passed on to the harness as one SIGINT, then raised."""
    exe = str(binary())
    command = ["arekf-bench", *args]
    env = dict(os.environ)
    if path:
        env["PYTHONPATH"] = os.pathsep.join(path + ([env["PYTHONPATH"]] if env.get("PYTHONPATH") else []))
    proc = subprocess.Popen(
        command,
        executable=exe,
        stdin=subprocess.DEVNULL,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        env=env,
        # Its own session: a terminal's Ctrl-C reaches Python only, which passes one SIGINT on
        # (a second would end the harness at once, docs/long-runs.md).
        start_new_session=True,
    )
    out: List[bytes] = []
    err: List[bytes] = []
    threads = [
        threading.Thread(target=_pump, args=(proc.stdout, out, None), daemon=True),
        threading.Thread(target=_pump, args=(proc.stderr, err, sys.stderr if echo else None), daemon=True),
    ]
    for t in threads:
        t.start()
    try:
        rc = proc.wait()
    except BaseException:
        # Ctrl-C (KeyboardInterrupt): the harness stops as on a terminal's Ctrl-C, publishing
        # nothing for `run` and keeping a sweep's or suite's journal for `resume=True`; a second
        # interrupt while it stops ends it at once.
        try:
            if proc.poll() is None:
                proc.send_signal(signal.SIGINT)
                proc.wait()
        except BaseException:
            if proc.poll() is None:
                proc.send_signal(signal.SIGINT)
            proc.wait()
        raise
    finally:
        for t in threads:
            t.join()
        for stream in (proc.stdout, proc.stderr):
            if stream is not None:
                stream.close()
    return command, rc, b"".join(out).decode("utf-8", "replace"), b"".join(err).decode("utf-8", "replace")


def _result(args: List[str], path: List[str], out: Optional[PathLike], echo: bool) -> Result:
    """Runs the command ``args`` into ``out`` (None: a new temporary folder) and reads it back."""
    temporary = out is None
    folder = _out(out, args[0])
    args = [*args, "--out", os.fspath(folder)]
    try:
        command, rc, stdout, stderr = _execute(args, path, echo)
    except BaseException:
        _remove_if_empty(folder, temporary)
        raise
    if rc not in (0, 1):
        _remove_if_empty(folder, temporary)
        raise HarnessError(_error_line(stderr), command, rc, stderr)
    result = Result(folder, command, rc, stdout, stderr)
    if rc == 1:
        failed = result.plugin_failures
        names = sorted({str(r.get("estimator")) for r in failed})
        first = next((line for line in stderr.splitlines() if line.startswith("error: run failed")), None)
        said = first[len("error: ") :] if first else _error_line(stderr)
        warnings.warn(
            f"{len(failed)} of {len(result.summary)} runs failed by a plug-in ({', '.join(names) or 'see stderr'}): "
            f"their rows have diverged_reason = 'plugin' (result.plugin_failures); the first: {said}",
            PluginFailureWarning,
            stacklevel=3,
        )
    return result


def _remove_if_empty(folder: Path, temporary: bool) -> None:
    """Removes the temporary folder made for ``out=None`` when the command wrote nothing."""
    if temporary:
        try:
            folder.rmdir()
        except OSError:
            pass


# ---- The commands -------------------------------------------------------------------------


def run(
    scenario: Optional[PathLike] = None,
    estimators: Union[None, EstimatorSpec, Sequence[EstimatorSpec]] = None,
    seeds: Optional[int] = None,
    seed: Optional[int] = None,
    set: Optional[Mapping[str, Any]] = None,  # noqa: A002 (the CLI's --set)
    jobs: Optional[int] = None,
    bound: Optional[str] = None,
    traces: bool = False,
    plugin_timeout: Optional[Timeout] = None,
    out: Optional[PathLike] = None,
    force_lock: bool = False,
    echo: bool = True,
) -> Result:
    """``arekf-bench run``: a scenario for some estimators over some seeds.

    Args:
        scenario: a preset name (``"paper"``, the default; ``"nominal"``, ``"matched"``, ...)
            or a scenario TOML file.
        estimators: built-in names (default ``ekf`` and ``arekf``), ``"exec:COMMAND"``
            plug-ins, and Python estimator classes or ``"module:Class"`` (served in a child
            process, docs/python.md).
        seeds: number of seeds (default 10); ``seed``: the first (default 0).
        set: scenario overrides, ``{"plant.m2": 1.5}`` (``--set plant.m2=1.5``).
        jobs: worker threads (default all cores); results do not depend on it.
        bound: the Cramér–Rao bound's Jacobian, ``"analytic"`` (default), ``"fd"`` or ``"off"``.
        traces: also write one trace CSV per run and the figures.
        plugin_timeout: plug-in limits in s: one number, or (start-up, each step).
        out: the output folder; None (the default) makes a new temporary folder.
        force_lock: take over the folder's lock even if it names another host.
        echo: copy the harness's stderr (progress, plug-in lines) to ``sys.stderr``.

    Returns:
        The :class:`Result`; runs failed by a plug-in are in ``plugin_failures``, with a
        :class:`PluginFailureWarning`.

    Raises:
        HarnessError: bad input (exit status 2), carrying the harness's one-line error.
    """
    path: List[str] = []
    args = ["run", *_opt("--scenario", scenario), *_estimators(estimators, path), *_timeout(plugin_timeout)]
    args += [*_opt("--seeds", seeds), *_opt("--seed", seed), *_pairs("--set", set), *_opt("--jobs", jobs)]
    args += [*_opt("--bound", bound), *_flag("--traces", traces)]
    args += _flag("--force-lock", force_lock)
    return _result(args, path, out, echo)


def sweep(
    grid: Mapping[str, Sequence[Any]],
    scenario: Optional[PathLike] = None,
    estimators: Union[None, EstimatorSpec, Sequence[EstimatorSpec]] = None,
    seeds: Optional[int] = None,
    seed: Optional[int] = None,
    set: Optional[Mapping[str, Any]] = None,  # noqa: A002
    jobs: Optional[int] = None,
    bound: Optional[str] = None,
    metric: Optional[str] = None,
    traces: bool = False,
    shard: Optional[str] = None,
    resume: bool = False,
    plugin_timeout: Optional[Timeout] = None,
    out: Optional[PathLike] = None,
    force_lock: bool = False,
    echo: bool = True,
) -> Result:
    """``arekf-bench sweep``: every cell of a parameter grid × estimators × seeds.

    Args:
        grid: the axes, ``{"plant.m2": [1, 2]}`` (``--grid plant.m2=1,2``); cells are the
            product of the axes, first axis slowest.
        metric: the metric of ``report.md`` and the grid figures (default ``est_rmse_q1``), or
            ``"diverged"``.
        shard: ``"I/N"`` or ``"auto"``: run one slice, joined later by ``arekf-bench merge``.
        resume: continue an interrupted sweep in ``out`` (which must then be given).

    The other arguments are :func:`run`'s. Returns a :class:`Result`; raises
    :class:`HarnessError` on bad input.
    """
    if resume and out is None:
        raise ValueError("resume=True continues a sweep in out=: give the folder")
    path: List[str] = []
    args = ["sweep", *_opt("--scenario", scenario), *_estimators(estimators, path), *_timeout(plugin_timeout)]
    args += [*_opt("--seeds", seeds), *_opt("--seed", seed), *_pairs("--set", set), *_opt("--jobs", jobs)]
    args += [*_opt("--bound", bound), *_grid(grid), *_opt("--shard", shard)]
    args += [*_opt("--metric", metric), *_flag("--traces", traces), *_flag("--resume", resume)]
    args += _flag("--force-lock", force_lock)
    return _result(args, path, out, echo)


def suite(
    estimators: Union[None, EstimatorSpec, Sequence[EstimatorSpec]] = None,
    seeds: Optional[int] = None,
    quick: bool = False,
    only: Union[None, str, Sequence[str]] = None,
    set: Optional[Mapping[str, Any]] = None,  # noqa: A002
    jobs: Optional[int] = None,
    bound: Optional[str] = None,
    shard: Optional[str] = None,
    resume: bool = False,
    plugin_timeout: Optional[Timeout] = None,
    out: Optional[PathLike] = None,
    force_lock: bool = False,
    echo: bool = True,
) -> Result:
    """``arekf-bench suite``: the benchmark battery, scored into a leaderboard (docs/suite.md).

    Args:
        estimators: default every built-in but ``truth``; names, ``"exec:COMMAND"``, classes.
        seeds: seeds per (scenario, estimator), default 20 (3 with ``quick``).
        quick: the smoke test: 3 seeds and 4 s runs (not numbers to compare).
        only: battery scenarios to run (a name or a list).
        set: run the battery on your arm (``plant.model``, ``plant.joints``, ... only).
        shard, resume: as for :func:`sweep`.

    The other arguments are :func:`run`'s. ``result.leaderboard`` is ``leaderboard.csv``.
    Raises :class:`HarnessError` on bad input.
    """
    if resume and out is None:
        raise ValueError("resume=True continues a suite in out=: give the folder")
    path: List[str] = []
    args = ["suite", *_estimators(estimators, path), *_timeout(plugin_timeout), *_opt("--seeds", seeds)]
    args += [*_opt("--jobs", jobs), *_flag("--quick", quick), *_many("--only", only)]
    args += [*_pairs("--set", set), *_flag("--resume", resume), *_opt("--shard", shard)]
    args += [*_flag("--force-lock", force_lock), *_opt("--bound", bound)]
    return _result(args, path, out, echo)


def replay(
    logs: Union[PathLike, Sequence[PathLike]],
    scenario: Optional[PathLike] = None,
    estimators: Union[None, EstimatorSpec, Sequence[EstimatorSpec]] = None,
    set: Optional[Mapping[str, Any]] = None,  # noqa: A002
    max_gap: Optional[float] = None,
    map: Optional[Mapping[str, str]] = None,  # noqa: A002 (the CLI's --map)
    truth_from: Optional[Mapping[str, str]] = None,
    decimate: Optional[int] = None,
    reading_noise: Optional[float] = None,
    seed: Optional[int] = None,
    plugin_timeout: Optional[Timeout] = None,
    jobs: Optional[int] = None,
    traces: bool = False,
    out: Optional[PathLike] = None,
    force_lock: bool = False,
    echo: bool = True,
) -> Result:
    """``arekf-bench replay``: the estimators open loop over recorded logs (docs/replay.md).

    Args:
        logs: one log file or a list (CSV, or traces written by ``run(traces=True)``).
        scenario: the arm's nominal model, Ts, sensor mode, Q, R, ... (default ``paper``).
        max_gap: the longest period between two rows, s (default 1).
        map: a quantity of the log format from a column of your file, ``{"y1":
            "joint1_pos*0.001534", "t": "stamp*1e-9"}`` (``--map NAME=COLUMN[*SCALE]``).
        truth_from: the more precise encoder, ``{"q1": "enc1*1e-4", "q2": "enc2*1e-4"}``.
        decimate: with ``truth_from``, a reading every N rows; ``reading_noise``: its noise, rad.
        seed: handed to plug-ins and of ``reading_noise`` (default 0).

    The other arguments are :func:`run`'s. Raises :class:`HarnessError` on bad input.
    """
    if isinstance(logs, (str, os.PathLike)):
        logs = [logs]
    path: List[str] = []
    args = ["replay", *[os.fspath(p) for p in logs], *_opt("--scenario", scenario)]
    args += [*_estimators(estimators, path), *_pairs("--set", set), *_opt("--max-gap", max_gap)]
    args += [a for k, v in (map or {}).items() for a in ("--map", f"{k}={v}")]
    if truth_from:
        args += ["--truth-from", ",".join(f"{k}={v}" for k, v in truth_from.items())]
    args += [*_opt("--decimate", decimate), *_opt("--reading-noise", reading_noise), *_opt("--seed", seed)]
    args += [*_timeout(plugin_timeout), *_opt("--jobs", jobs), *_flag("--traces", traces)]
    args += [*_flag("--force-lock", force_lock)]
    return _result(args, path, out, echo)


def check(
    model: Optional[PathLike] = None,
    scenario: Optional[PathLike] = None,
    set: Optional[Mapping[str, Any]] = None,  # noqa: A002
    states: Optional[int] = None,
    tolerance: Optional[float] = None,
    tol_mass: Optional[float] = None,
    tol_bias: Optional[float] = None,
    tol_qacc: Optional[float] = None,
    tol_traj: Optional[float] = None,
    junit: Optional[PathLike] = None,
    allow_unmodelled: bool = False,
    echo: bool = True,
) -> CheckResult:
    """``arekf-bench check``: MuJoCo against the analytic model (docs/check.md).

    Args:
        model: an MJCF file or a built-in model name (default: the scenario's, else
            ``two_link``).
        scenario: whose ``[nominal]`` section is the analytic model (default Table I).
        set: ``{"nominal.m2": 1.2}`` changes the analytic model; ``plant.*`` both sides.
        states: random states compared at (default 10000).
        tolerance: one tolerance for every quantity; ``tol_mass``, ``tol_bias``,
            ``tol_qacc``, ``tol_traj`` win for theirs.
        junit: also write a JUnit XML report to this file.
        allow_unmodelled: compare with what the analytic model cannot hold switched off.

    Returns:
        A :class:`CheckResult`, ``ok=False`` beyond tolerance (exit status 1).

    Raises:
        HarnessError: bad input (exit status 2), carrying the harness's one-line error.
    """
    args = ["check", *_opt("--model", model), *_opt("--scenario", scenario), *_pairs("--set", set)]
    args += [*_opt("--states", states), *_opt("--tolerance", tolerance), *_opt("--tol-mass", tol_mass)]
    args += [*_opt("--tol-bias", tol_bias), *_opt("--tol-qacc", tol_qacc), *_opt("--tol-traj", tol_traj)]
    args += ["--format", "json", *_opt("--junit", junit), *_flag("--allow-unmodelled", allow_unmodelled)]
    command, rc, stdout, stderr = _execute(args, [], echo)
    if rc not in (0, 1):
        raise HarnessError(_error_line(stderr), command, rc, stderr)
    try:
        report = json.loads(stdout)
    except ValueError as exc:
        raise HarnessError(f"check printed no JSON report: {stdout[:200]!r}", command, rc, stderr) from exc
    return CheckResult(report, command, rc, stderr)


for _cls in (HarnessError, PluginFailureWarning, Rows, Result, CheckResult):
    _cls.__module__ = "arekf_bench"
