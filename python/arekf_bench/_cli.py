"""The ``arekf-bench`` command of the wheel: a console script that execs the binary shipped in
this package (found from ``Path(__file__)``, beside ``libmujoco.so.3.17.0``)."""

import os
import sys


def main() -> None:
    """Replaces this process with ``arekf-bench ARGS...`` (exit status and signals are the
    binary's own)."""
    from arekf_bench._api import binary

    try:
        exe = str(binary())
    except FileNotFoundError as exc:
        print(f"error: {exc}", file=sys.stderr)
        sys.exit(2)
    os.execv(exe, ["arekf-bench", *sys.argv[1:]])


if __name__ == "__main__":
    main()
