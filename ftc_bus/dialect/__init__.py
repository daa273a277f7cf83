"""The project's MAVLink 2 dialect: pymavlink's common set plus `ftc.xml`.

The Python module is generated with pymavlink's own `mavgen` the first time it is needed, into a
cache folder keyed by the hash of `ftc.xml` and the pymavlink version (never into site-packages),
and imported from there. Generation is atomic (write then rename), so services that start at the
same moment cannot see a half-written module.
"""

from __future__ import annotations

import contextlib
import hashlib
import io
import importlib.util
import os
import py_compile
import shutil
import tempfile
from functools import lru_cache
from pathlib import Path
from types import ModuleType

import pymavlink
from pymavlink.generator import mavgen

XML_PATH = Path(__file__).with_name("ftc.xml")
_COMMON_XMLS = ("common.xml", "standard.xml", "minimal.xml")


def _cache_root() -> Path:
    root = os.environ.get("FTC_CACHE_DIR") or os.path.join(
        os.environ.get("XDG_CACHE_HOME", os.path.expanduser("~/.cache")), "ftc-stack")
    return Path(root) / "mavlink"


def _module_path() -> Path:
    digest = hashlib.sha256(XML_PATH.read_bytes() + pymavlink.__version__.encode())
    return _cache_root() / f"ftc_{digest.hexdigest()[:16]}.py"


def _generate(target: Path) -> None:
    definitions = Path(pymavlink.__file__).parent / "dialects" / "v20"
    target.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=target.parent) as work:
        for name in _COMMON_XMLS:
            shutil.copy(definitions / name, work)
        shutil.copy(XML_PATH, work)
        out = Path(work) / "ftc.py"
        opts = mavgen.Opts(output=str(out), wire_protocol="2.0", language="Python3", validate=False)
        # mavgen prints its progress on stdout; keep service logs clean.
        with contextlib.redirect_stdout(io.StringIO()):
            ok = mavgen.mavgen(opts, [str(Path(work) / "ftc.xml")])
        if not ok or not out.exists():
            raise RuntimeError(f"mavgen failed to generate the ftc dialect from {XML_PATH}")
        os.replace(out, target)


@lru_cache(maxsize=1)
def load() -> ModuleType:
    """Return the generated dialect module (generating it on first use)."""
    path = _module_path()
    if not path.exists():
        _generate(path)
    if not Path(importlib.util.cache_from_source(str(path))).exists():
        # its bytecode, written even where PYTHONDONTWRITEBYTECODE is set: compiling the 1.8 MB
        # module costs every process that loads it 0.3 s (py_compile also writes atomically)
        py_compile.compile(str(path), doraise=True)
    spec = importlib.util.spec_from_file_location("ftc_mavlink_dialect", path)
    assert spec is not None and spec.loader is not None, path
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def enum_names(enum: str) -> dict[int, str]:
    """Value -> entry name without the enum's prefix: enum_names("FTC_FAULT_KIND")[1] == "DAMAGE"."""
    return {v: e.name.removeprefix(f"{enum}_") for v, e in load().enums[enum].items()}
