"""The ground station's Rerun dashboard: modes refused by name, the blueprint stored with the
recording, one tab per vehicle."""

from __future__ import annotations

import subprocess
import sys

import pytest

from ground_station.dashboard import blueprint, open_stream

RECORD_TWO = """
import sys
from ground_station.dashboard import open_stream
stream, url = open_stream("record", sys.argv[1], [3, 4])
assert url is None
stream.flush()
"""


@pytest.mark.parametrize("mode, url, message", [("vr", None, "viewer mode must be one of"),
                                                ("connect", None, "needs --connect URL")])
def test_a_bad_viewer_mode_is_refused_by_name(tmp_path, mode, url, message):
    with pytest.raises(ValueError, match=message):
        open_stream(mode, tmp_path / "x.rrd", [1], url)


def test_one_tab_per_vehicle_and_the_blueprint_is_in_the_recording(tmp_path):
    import rerun.chunk as chunk
    assert len(blueprint([3, 4]).root_container.contents) == 2          # Tabs: vehicle 3, vehicle 4
    path = tmp_path / "two.rrd"
    subprocess.run([sys.executable, "-c", RECORD_TWO, str(path)], check=True, timeout=60)
    reader = chunk.RrdReader(str(path))
    [bp] = reader.blueprints()
    schema = str(reader.store(store=bp).schema())
    assert schema.count("ContainerBlueprint:display_name") >= 2
    recording = str(reader.store().schema())
    for vid in (3, 4):                      # the static scene: outline and body axes per vehicle
        assert f"Entity path: /vehicle/{vid}/pose/aircraft/outline\n" in recording
        assert f"Entity path: /vehicle/{vid}/pose/aircraft/body_axes\n" in recording
