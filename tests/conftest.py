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
    from ftc_stack.scenario import variant_text
    return variant_text(**overrides)
