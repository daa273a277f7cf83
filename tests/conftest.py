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


# --- tiers (pyproject.toml's markers) -------------------------------------------------------------
# system: the module starts services as OS processes over a real Zenoh session (or drives tools that
# do); slow: marked by hand on a test measured at tens of seconds or more (scripts/test.sh prints the
# durations). A test marked by hand keeps its marks; every other test is `unit`.
SYSTEM_MODULES = {"test_bench_smoke", "test_campaign_run", "test_compose", "test_conditions", "test_dashboard",
                  "test_fcc_flight", "test_fcc_operator", "test_fleet", "test_ground_web", "test_integration",
                  "test_isolation_bus", "test_mavlink_bridge", "test_multihost", "test_run_end", "test_security"}


# scripts/test.sh runs the tests on every core (pytest-xdist, --dist loadgroup). A module whose tests
# share a module-scoped fixture (a flight, a campaign, a calibration) keeps them on one worker, so
# that the fixture runs once; the slow tests are handed out first, so that none starts last.
SHARED_FIXTURE_MODULES = {"test_campaign_run", "test_compose", "test_disturbance_mrac", "test_faults",
                          "test_fcc_flight", "test_fleet", "test_fuzz", "test_gtm_model", "test_gtm_plant",
                          "test_integration", "test_kinematic_bank", "test_multihost"}


def pytest_collection_modifyitems(config, items):
    for item in items:
        module = item.module.__name__.rsplit(".", 1)[-1]
        if module in SYSTEM_MODULES:
            item.add_marker(pytest.mark.system)
        if not item.get_closest_marker("system") and not item.get_closest_marker("unit"):
            item.add_marker(pytest.mark.unit)
        if module in SHARED_FIXTURE_MODULES:
            item.add_marker(pytest.mark.xdist_group(module))
    items.sort(key=lambda item: item.get_closest_marker("slow") is None)      # stable: files keep their order
