"""The operating-point file read back: every malformed field is an OperatingPointError (the FCC and the
detector then refuse to start with exit 2), never another exception."""

import json

import pytest

from ftc_aircraft.operating_point import OperatingPoint, OperatingPointError, read
from plant_service.linear_gtm import LinearGTM
from plant_service.trim import operating_point

GOOD = operating_point(LinearGTM(0.02)).to_dict()


def test_a_written_operating_point_reads_back_the_same(tmp_path):
    path = tmp_path / "op.json"
    operating_point(LinearGTM(0.02)).write(path)
    assert read(path).to_dict() == GOOD
    (damaged,) = read(path).damage_models       # the linear GTM's one case: (A2, B2, f0) of (4.4.1), sampled
    assert (damaged.case, damaged.A.shape, sorted(damaged.B_by_input)) == (1, (9, 9), ["elevator_deg", "rudder_deg"])
    assert abs(damaged.f).max() > 0 and not (damaged.A == read(path).A).all()


@pytest.mark.parametrize("change", [
    {"x0": "nine"}, {"A": [[1.0]]}, {"u0": [float("nan"), 0.0]}, {"design": {}}, {"design": "x"},
    {"servos": {"ideal": True}}, {"B_by_input": {"elevator_deg": "x"}}, {"trim_command": [1, 2]},
    {"schedule": [{"at_s": 1.0}]}, {"schedule": [{"at_s": 1.0, "ramp_s": 1.0, "eas_kts": 90.0, "x0": [1.0],
                                                   "trim_command": {}}]}, {"schedule": 5},
    {"damage_models": [{**GOOD["damage_models"][0], "A": [[1.0]]}]},
    {"damage_models": [{**GOOD["damage_models"][0], "f": [float("inf")] * 9}]},
    {"damage_models": [{"case": 1}]}, {"damage_models": [{**GOOD["damage_models"][0], "case": "one"}]},
])
def test_every_malformed_field_is_an_operating_point_error(change):
    with pytest.raises(OperatingPointError):
        OperatingPoint.from_dict({**GOOD, **change})


def test_an_unreadable_file_is_an_operating_point_error(tmp_path):
    for text in ("{not json", "[1, 2]"):
        (tmp_path / "op.json").write_text(text)
        with pytest.raises(OperatingPointError):
            read(tmp_path / "op.json")
    missing = {k: v for k, v in GOOD.items() if k != "design"}
    (tmp_path / "op.json").write_text(json.dumps(missing))
    with pytest.raises(OperatingPointError, match="'design' missing"):
        read(tmp_path / "op.json")
