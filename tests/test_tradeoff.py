"""`ftc tradeoff`: the damage front's delay against false alarms (ftc_stack/tradeoff.py)."""

from __future__ import annotations

import numpy as np
import pytest

from ftc_bus.errors import ConfigError
from ftc_stack import tradeoff
from ftc_stack.cli import main

pytestmark = pytest.mark.unit


def test_the_replayed_cusum_restarts_at_each_alarm_and_scales_with_the_threshold():
    llr = np.zeros((20, 2))
    llr[2:6, 0] = 5.0        # case 0: S = 3, 6, 9, 12 (ν = 2) then decays
    llr[10:12, 1] = 10.0     # case 1: S = 8, 16
    thresholds = np.array([[7.0, 100.0], [100.0, 100.0], [7.0, 7.0]])
    alarms = tradeoff.cusum_alarms(llr, thresholds, drift=2.0)
    assert alarms[0] == [(4, 0)]          # 9 > 7 at k = 4; restarted: 3 more from k = 5 does not reach 7
    assert alarms[1] == []
    assert alarms[2] == [(4, 0), (10, 1), (11, 1)]    # the other case too, and again after its restart
    ones = tradeoff.cusum_alarms(llr, np.array([[1.0, 1.0]]), drift=2.0)[0]
    assert [k for k, _c in ones] == [2, 3, 4, 5, 10, 11]


def test_flight_levels_and_seeds_parse_or_say_what_is_wrong():
    assert tradeoff.levels(["1:8-10", "3:18,19"], "--flights") == [(1.0, [8, 9, 10]), (3.0, [18, 19])]
    for bad in ("8-10", "x:1", "-1:2", "1:", "1:a-b"):
        with pytest.raises(ConfigError, match="--flights|seeds"):
            tradeoff.levels([bad], "--flights")


def test_cli_refuses_missing_flights_entries_and_margins(tmp_path, capsys):
    base = ["tradeoff", "--campaign", "campaigns/detector_gtm.toml", "--out", str(tmp_path)]
    assert main(base + ["--entry", "90 kt: 30 min nominal flight", "--flights", "1:8"]) == 2
    assert "--damage-flights" in capsys.readouterr().err
    assert main(base + ["--entry", "no such entry", "--flights", "1:8", "--damage-flights", "1:8"]) == 2
    assert "no such entry" in capsys.readouterr().err
    assert main(base + ["--entry", "90 kt: 30 min nominal flight", "--flights", "1:8", "--damage-flights", "1:8",
                        "--margins", "0,1"]) == 2
    assert "--margins" in capsys.readouterr().err


@pytest.mark.slow
def test_a_small_tradeoff_writes_a_table_row_per_level_and_margin_and_a_png(tmp_path, capsys):
    code = main(["tradeoff", "--campaign", "campaigns/detector_gtm.toml", "--entry", "90 kt: 30 min nominal flight",
                 "--flights", "1:8", "--damage-flights", "1:8", "--duration", "45", "--onset", "40",
                 "--after-onset", "5", "--margins", "0.5,1", "--processes", "2", "--out", str(tmp_path)])
    assert code == 0
    text = (tmp_path / "tradeoff.md").read_text()
    rows = [line for line in text.splitlines() if line.startswith("| 1 |")]
    assert [row.split("|")[2].strip() for row in rows] == ["0.5", "1"]
    # the wing-tip loss (case 4) is seen within a second and named at both margins
    header = next(line for line in text.splitlines() if line.startswith("| σ"))
    column = header.split("|").index(" case 4: worst delay [s], named ")
    for row in rows:
        delay, named = row.split("|")[column].split(",")
        assert float(delay) < 1.0 and named.strip() == "1/1", row
    assert (tmp_path / "tradeoff-90-kt-30-min-nominal-flight.png").stat().st_size > 10_000
