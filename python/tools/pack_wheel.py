"""Packs the arekf-bench wheel (called by scripts/wheel; docs/python.md, "What the wheel holds").

    pack_wheel.py ROOT STAGE_WHEEL MUJOCO_WHEEL OUT_DIR

STAGE_WHEEL is the wheel maturin built with `bindings = bin`: its binary (linked by zig against
glibc 2.28, RUNPATH $ORIGIN) and its platform tag are taken from it. MUJOCO_WHEEL is the pinned
`mujoco==3.17.0` wheel: libmujoco.so.3.17.0 and MuJoCo's license files come from it. The
Python package is ROOT/python/arekf_bench, the metadata ROOT/python/pyproject.toml's
[project] table with the version of ROOT/Cargo.toml. Prints the wheel's path.

The wheel's layout: arekf_bench/ holds the Python package, the binary `arekf-bench` and
libmujoco.so.3.17.0 side by side, with the license files; the console script `arekf-bench`
execs the binary. Entries are sorted and dated 1980-01-01, so the same inputs give the same
bytes.
"""

import base64
import hashlib
import io
import sys
import tomllib
import zipfile
from pathlib import Path

MUJOCO_LIB = "libmujoco.so.3.17.0"
MUJOCO_LIB_SHA256 = "23496b023ee80fb61ab71167e94bc649f9941710fde96b18bb8204fb332523ad"
MUJOCO_WHEEL_SHA256 = "d66928d86a2d1b601bbaa4dc11db50214d17d5301bb8afd84721313b67ff0874"
EPOCH = (1980, 1, 1, 0, 0, 0)


def sha256(data):
    return hashlib.sha256(data).hexdigest()


def fail(msg):
    print(f"pack_wheel: {msg}", file=sys.stderr)
    sys.exit(1)


def main(root, stage, mujoco, out_dir):
    root = Path(root)
    crate = tomllib.loads((root / "Cargo.toml").read_text(encoding="utf-8"))["package"]
    project = tomllib.loads((root / "python" / "pyproject.toml").read_text(encoding="utf-8"))["project"]
    version = crate["version"]
    name = project["name"]
    dist = name.replace("-", "_")

    with zipfile.ZipFile(stage) as z:
        names = z.namelist()
        bins = [n for n in names if n.endswith(".data/scripts/arekf-bench")]
        if len(bins) != 1:
            fail(f"{stage}: expected one .data/scripts/arekf-bench, found {bins}")
        binary = z.read(bins[0])
        wheel_meta = z.read(next(n for n in names if n.endswith(".dist-info/WHEEL"))).decode()
    tags = [line.split(":", 1)[1].strip() for line in wheel_meta.splitlines() if line.startswith("Tag:")]
    if len(tags) != 1:
        fail(f"{stage}: expected one Tag in its WHEEL, found {tags}")

    mujoco_bytes = Path(mujoco).read_bytes()
    if sha256(mujoco_bytes) != MUJOCO_WHEEL_SHA256:
        fail(f"{mujoco}: sha256 mismatch")
    with zipfile.ZipFile(io.BytesIO(mujoco_bytes)) as z:
        lib = z.read(f"mujoco/{MUJOCO_LIB}")
        info = "mujoco-3.17.0.dist-info/licenses/"
        mj_license = z.read(info + "LICENSE")
        mj_third_party = z.read(info + "LICENSES_THIRD_PARTY.md")
    if sha256(lib) != MUJOCO_LIB_SHA256:
        fail(f"{MUJOCO_LIB}: sha256 mismatch")

    files = {}  # path in the wheel -> (bytes, executable)
    pkg = root / "python" / "arekf_bench"
    for path in sorted(pkg.iterdir()):
        if path.is_file() and (path.suffix == ".py" or path.name == "py.typed") and path.name != "_version.py":
            files[f"arekf_bench/{path.name}"] = (path.read_bytes(), False)
    files["arekf_bench/_version.py"] = (
        f'"""The crate version, written by scripts/wheel from Cargo.toml."""\n\nversion = "{version}"\n'.encode(),
        False,
    )
    for shim in ("arekf_bench_plugin.py", "arekf_bench_arm.py"):
        files[shim] = ((root / "python" / shim).read_bytes(), False)
    files["arekf_bench/arekf-bench"] = (binary, True)
    files[f"arekf_bench/{MUJOCO_LIB}"] = (lib, False)
    files["arekf_bench/licenses/MuJoCo-LICENSE"] = (mj_license, False)
    files["arekf_bench/licenses/MuJoCo-LICENSES_THIRD_PARTY.md"] = (mj_third_party, False)
    files["arekf_bench/licenses/LICENSE-robosuite"] = ((root / "models" / "LICENSE-robosuite").read_bytes(), False)

    info = f"{dist}-{version}.dist-info"
    meta = [
        "Metadata-Version: 2.1",
        f"Name: {name}",
        f"Version: {version}",
        f"Summary: {project['description']}",
        f"License: {project['license']['text']}",
        f"Requires-Python: {project['requires-python']}",
    ]
    for extra, deps in project.get("optional-dependencies", {}).items():
        meta.append(f"Provides-Extra: {extra}")
        meta += [f'Requires-Dist: {d}; extra == "{extra}"' for d in deps]
    files[f"{info}/METADATA"] = (("\n".join(meta) + "\n").encode(), False)
    files[f"{info}/WHEEL"] = (
        (
            "Wheel-Version: 1.0\nGenerator: arekf-bench scripts/wheel\nRoot-Is-Purelib: false\n"
            + "".join(f"Tag: {t}\n" for t in tags)
        ).encode(),
        False,
    )
    scripts = "".join(f"{k} = {v}\n" for k, v in project.get("scripts", {}).items())
    files[f"{info}/entry_points.txt"] = (f"[console_scripts]\n{scripts}".encode(), False)

    record = []
    for path, (data, _) in sorted(files.items()):
        digest = base64.urlsafe_b64encode(hashlib.sha256(data).digest()).rstrip(b"=").decode()
        record.append(f"{path},sha256={digest},{len(data)}")
    record.append(f"{info}/RECORD,,")
    files[f"{info}/RECORD"] = (("\n".join(record) + "\n").encode(), False)

    out = Path(out_dir) / f"{dist}-{version}-{tags[0]}.whl"
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_suffix(".whl.partial")
    # RECORD last, the rest sorted, as the wheel spec recommends.
    order = sorted(p for p in files if not p.endswith("/RECORD")) + [f"{info}/RECORD"]
    with zipfile.ZipFile(tmp, "w", compression=zipfile.ZIP_DEFLATED, compresslevel=9) as z:
        for path in order:
            data, executable = files[path]
            zi = zipfile.ZipInfo(path, EPOCH)
            zi.compress_type = zipfile.ZIP_DEFLATED
            zi.external_attr = (0o100755 if executable else 0o100644) << 16
            z.writestr(zi, data)
    tmp.replace(out)
    print(out)


if __name__ == "__main__":
    if len(sys.argv) != 5:
        fail("usage: pack_wheel.py ROOT STAGE_WHEEL MUJOCO_WHEEL OUT_DIR")
    main(*sys.argv[1:])
