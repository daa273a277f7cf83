"""The NASA GTM T2: aerodynamic database, rigid-body model, actuators, trim; the compiled kernel."""

import hashlib
import importlib.util
from pathlib import Path

_HERE = Path(__file__).resolve().parent
PARAMS = _HERE.parent / "gtm_data" / "gtm_t2_params.json"      # the GTM T2 parameters (gtm_data/README)
_COMPILED = ("kernel", "sample_step")
_SERVOS = Path(str(importlib.util.find_spec("ftc_aircraft.servos").origin))    # type: ignore[union-attr]
# (ftc_aircraft/servos.py: compiled into sample_step.step)


def _drop_stale_numba_cache() -> None:
    """numba keys each cached function on its own file only: after kernel.py (or the servo step,
    ftc_aircraft/servos.py) changes, the cached sample_step.step would still carry the old code
    compiled in. So the cache of both files is dropped together whenever any of the sources
    changes (a stamp of their hash sits beside it)."""
    cache = _HERE / "__pycache__"
    sources = [_HERE / f"{name}.py" for name in _COMPILED] + [_SERVOS]
    digest = hashlib.sha256(b"".join(path.read_bytes() for path in sources)).hexdigest()
    stamp = cache / "numba-sources.sha256"
    try:
        if stamp.read_text() == digest:
            return
    except OSError:
        pass
    try:
        for name in _COMPILED:
            for stale in [*cache.glob(f"{name}.*.nbi"), *cache.glob(f"{name}.*.nbc")]:
                stale.unlink(missing_ok=True)
        cache.mkdir(exist_ok=True)
        stamp.write_text(digest)
    except OSError:           # a read-only tree: numba caches elsewhere (NUMBA_CACHE_DIR), nothing to drop here
        pass


_drop_stale_numba_cache()
