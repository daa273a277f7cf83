"""The fuzz targets (tests/fuzz_targets.py) with a few hundred cases each; bench/fuzz.py runs 100k."""

import pytest
from tests import fuzz_targets

CASES = 300


@pytest.fixture(scope="module", autouse=True)
def _nodes():
    yield
    fuzz_targets.close_nodes()


@pytest.mark.parametrize("name", sorted(fuzz_targets.TARGETS))
def test_fuzz(name):
    fuzz_targets.run(name, CASES)
