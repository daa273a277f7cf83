"""Convert NASA's GTM T2 aerodynamic database (.mat) and parameters into the project's own copy.

Run by a developer when the source data changes (the services read only their own copy):
    .venv/bin/python tools/convert_gtm_data.py SOURCE_DIR plant_service/gtm_data
(SOURCE_DIR: the folder with GTM_DesignSim's T2_polynomial_aerodatabase.mat and gtm_t2_params.json)
Every table becomes arrays "<table>/<field>" in one uncompressed .npz (loads faster than the .mat);
the parameter JSON is copied byte for byte.
"""

from __future__ import annotations

import shutil
import sys
from pathlib import Path

import numpy as np
import scipy.io as sio


def _flatten(prefix: str, obj, out: dict) -> None:
    if hasattr(obj, "_fieldnames"):
        for name in obj._fieldnames:
            _flatten(f"{prefix}/{name}", getattr(obj, name), out)
    elif isinstance(obj, str) or (isinstance(obj, np.ndarray) and obj.dtype.kind in "OU"):
        out[prefix] = np.asarray(obj, dtype=str)      # names and notes
    else:
        out[prefix] = np.asarray(obj, dtype=float)


def convert(source: Path, target: Path) -> None:
    raw = sio.loadmat(source / "T2_polynomial_aerodatabase.mat", squeeze_me=True, struct_as_record=False)
    arrays: dict = {}
    for name, value in raw.items():
        if not name.startswith("__"):
            _flatten(name, value, arrays)
    target.mkdir(parents=True, exist_ok=True)
    np.savez(target / "gtm_t2_aero.npz", **arrays)     # uncompressed: loads fastest
    shutil.copy(source / "gtm_t2_params.json", target / "gtm_t2_params.json")


if __name__ == "__main__":
    convert(Path(sys.argv[1]), Path(sys.argv[2]))
