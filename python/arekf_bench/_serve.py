"""The plug-in child of a Python estimator class passed to ``arekf_bench.run(estimators=[...])``:

    python -m arekf_bench._serve MODULE:CLASS

imports CLASS from MODULE and serves it with ``arekf_bench.plugin.serve`` under the name
:func:`plugin_name` gives. The protocol streams are taken before the import, so a ``print`` at
import time lands on stderr, not in the protocol.
"""

import importlib
import re
import sys

from arekf_bench import plugin


def plugin_name(cls: type) -> str:
    """The name a class is served under: its ``name`` attribute when that is a string, else
    its class name in lowercase with anything but letters, digits, ``-`` and ``_`` left out
    (``MyFilter`` is ``myfilter``)."""
    name = getattr(cls, "name", None)
    if isinstance(name, str):
        return name
    return re.sub(r"[^a-z0-9_-]", "", cls.__name__.lower())


def main(argv: list) -> None:
    """Serves the class ``argv[1]`` (``MODULE:CLASS``)."""
    if len(argv) != 2 or ":" not in argv[1]:
        raise SystemExit("usage: python -m arekf_bench._serve MODULE:CLASS")
    fin, fout = plugin._protocol_streams()
    module, _, qualname = argv[1].partition(":")
    obj = importlib.import_module(module)
    for part in qualname.split("."):
        obj = getattr(obj, part)
    plugin.serve(obj, name=plugin_name(obj), stdin=fin, stdout=fout)


if __name__ == "__main__":
    main(sys.argv)
