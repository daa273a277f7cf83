"""The FCC's adaptive state on disk, so that a restarted FCC resumes where it was (pure file I/O).

Written after every answered sample, before the answer goes out (so the file is never older than
what the plant has seen), atomically (a temporary file renamed over the old one). It carries a
fingerprint of the configuration that made it; a checkpoint of another configuration is refused.
"""

from __future__ import annotations

import hashlib
import json
import os
import pickle
from pathlib import Path

from ftc_aircraft.operating_point import OperatingPoint
from ftc_bus.errors import ConfigError


class CheckpointError(ConfigError):
    pass


def fingerprint(op: OperatingPoint, *configs) -> str:
    """Of the operating point and the FCC's configuration objects (their repr)."""
    text = json.dumps(op.to_dict(), sort_keys=True) + "".join(repr(c) for c in configs)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def save(path: str | Path, print_: str, state: dict) -> None:
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "wb") as f:
        pickle.dump({"fingerprint": print_, **state}, f, protocol=pickle.HIGHEST_PROTOCOL)
    os.replace(tmp, path)


def load(path: str | Path, print_: str) -> dict:
    """The saved state; CheckpointError naming the problem when it is missing, unreadable or of
    another configuration. (pickle: only for files this FCC wrote itself.)"""
    try:
        with open(path, "rb") as f:
            state = pickle.load(f)
    except FileNotFoundError:
        raise CheckpointError(f"no checkpoint at {path}") from None
    except (OSError, pickle.UnpicklingError, EOFError, AttributeError, ValueError) as exc:
        raise CheckpointError(f"checkpoint {path} is unreadable: {exc}") from None
    if not isinstance(state, dict) or state.get("fingerprint") != print_:
        raise CheckpointError(f"checkpoint {path} was written for another configuration (operating point "
                              "or [fcc]); remove it to start afresh")
    return state
