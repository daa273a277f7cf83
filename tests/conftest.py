import os
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


@pytest.fixture(autouse=True, scope="session")
def _private_dialect_cache(tmp_path_factory):
    """Generate the MAVLink dialect into a test-private cache, as a fresh machine would."""
    os.environ["FTC_CACHE_DIR"] = str(tmp_path_factory.mktemp("ftc-cache"))
    yield


def scenario_text(**overrides) -> str:
    """The shipped scenario with [scenario] fields replaced (e.g. duration_s=20.0)."""
    from ftc_stack.scenario import DEFAULT_SCENARIO
    lines = DEFAULT_SCENARIO.read_text().splitlines()
    out, section = [], None
    for line in lines:
        stripped = line.strip()
        if stripped.startswith("["):
            section = stripped
        key = stripped.split("=", 1)[0].strip() if "=" in stripped else None
        full = f"{section}.{key}"
        replaced = False
        for name, value in overrides.items():
            table, field = name.split("__") if "__" in name else ("scenario", name)
            if full == f"[{table}].{field}":
                out.append(f"{field} = {value!r}".replace("'", '"'))
                replaced = True
        if not replaced:
            out.append(line)
    return "\n".join(out) + "\n"
