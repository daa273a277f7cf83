"""`ftc calibrate`: detector scales and thresholds from nominal flight, as the node sees it."""

import dataclasses
from pathlib import Path

import pytest

from ftc_stack import calibration, cli
from ftc_stack import scenario as scenario_mod

SC = scenario_mod.load(scenario_mod.DEFAULT_SCENARIO)


@pytest.mark.slow
def test_reproduces_the_shipped_linear_threshold_and_scales():
    """The shipped η1 is 2 × the largest J1 of a 120 s healthy flight on the shipped scales; the
    shipped scales are the rounded nominal amplitudes."""
    sc = dataclasses.replace(SC, duration_s=120.0)
    kept = calibration.calibrate(sc, margin=2.0, rescale=False)
    assert kept.healthy_threshold == pytest.approx(SC.detector.damage.healthy_threshold, rel=0.05)
    assert kept.state_scale == SC.detector.state_scale
    measured = calibration.calibrate(sc, margin=2.0)
    for got, shipped in zip(measured.state_scale + measured.input_scale,
                            SC.detector.state_scale + SC.detector.input_scale):
        assert got == pytest.approx(shipped, rel=0.2)
    # a lower quantile gives a lower threshold (and the statistic is the one after settling)
    q = calibration.calibrate(sc, margin=2.0, quantile=0.5, rescale=False)
    assert q.healthy_threshold < kept.healthy_threshold
    assert len(kept.healthy_statistic) == sc.samples - 1 - int(round(SC.detector.damage.settle_s / SC.period_s))


@pytest.mark.slow
def test_the_output_sensor_threshold_is_measured_and_the_shipped_one_has_its_margin():
    """sensor_12_3_linear.toml's output-sensor check: 2 × the largest R of its healthy flight is
    printed; the shipped threshold is 10.8 × that R (README). A scenario without the check prints none."""
    sc = scenario_mod.load(scenario_mod.DEFAULT_SCENARIO.with_name("sensor_12_3_linear.toml"))
    measured = calibration.calibrate(sc, margin=2.0, rescale=False)
    assert 0 < measured.output_sensor_threshold < sc.detector.output_sensor.threshold
    assert sc.detector.output_sensor.threshold / (measured.output_sensor_threshold / 2) == pytest.approx(10.8, rel=0.05)
    assert "[output_sensor]\nthreshold = " in measured.toml()
    assert "output_sensor" not in calibration.calibrate(dataclasses.replace(SC, duration_s=40.0), rescale=False).toml()


def test_nominal_flight_drops_damage_and_faults_and_keeps_wind():
    text = (scenario_mod.DEFAULT_SCENARIO.read_text()
            + '\n[[faults]]\nkind = "actuator"\nsurface = "ELLOB"\nmode = "lock"\nat_s = 10.0\n'
            + '\n[[faults]]\nkind = "wind"\nsigma_w_ftps = 1.0\nat_s = 5.0\n')
    sc = scenario_mod.parse(text)
    assert sc.damage and {f.kind for f in sc.faults} == {"actuator", "wind"}
    nominal = calibration.nominal(sc)
    assert nominal.damage == () and [f.kind for f in nominal.faults] == ["wind"]


def test_cli_prints_a_detector_table_and_refuses_bad_options(capsys):
    assert cli.main(["calibrate", "--duration", "30", "--keep-scales"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("# a detector calibration (ftc_stack/calibrations/<name>.toml) from 30 s")
    assert "[damage]\nhealthy_threshold = " in out
    assert "[front]\nsigma = " in out          # the linear GTM's damage case is the front's hypothesis
    assert cli.main(["calibrate", "--quantile", "1.5"]) == 2
    assert "quantile" in capsys.readouterr().err
    assert cli.main(["calibrate", "--duration", "10"]) == 2         # not longer than the settling time
    assert cli.main(["calibrate", "--seeds", "1,x"]) == 2
    assert "--seeds" in capsys.readouterr().err
    assert cli.main(["calibrate", "--turbulence", "1,-3", "--duration", "30"]) == 2
    assert "turbulence" in capsys.readouterr().err
    assert cli.main(["calibrate", "--turbulence", "1,3", "--duration", "30"]) == 2     # no wind to set σ on
    assert "wind" in capsys.readouterr().err
    campaign = str(Path(__file__).resolve().parent.parent / "campaigns" / "detector_gtm.toml")
    assert cli.main(["calibrate", "--campaign", campaign, "--entry", "no such entry"]) == 2
    assert "90 kt: 30 min nominal flight" in capsys.readouterr().err


def test_an_internal_failure_exits_1_with_its_traceback_not_2(tmp_path):
    """Exit 2 is a configuration the stack refuses (ConfigError). A ValueError raised inside the
    calibration's flights is a failure of the stack: the real `ftc` process exits 1 and prints the
    traceback, instead of calling it a bad configuration."""
    import subprocess
    import sys

    script = ("import sys; from ftc_stack import calibration, cli\n"
              "def broken(*args, **kwargs): raise ValueError('a bug inside a flight')\n"
              "calibration.flight = broken\n"
              "sys.exit(cli.main(['calibrate', '--duration', '30']))\n")
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 1, proc.stderr
    assert "Traceback" in proc.stderr and "ValueError: a bug inside a flight" in proc.stderr
    bad = subprocess.run([sys.executable, "-m", "ftc_stack.cli", "calibrate", "--quantile", "1.5"],
                         capture_output=True, text=True, timeout=120)
    assert bad.returncode == 2 and "Traceback" not in bad.stderr and "quantile in (0, 1]" in bad.stderr


@pytest.mark.slow
def test_several_seeds_calibrate_on_every_realization():
    """Sensor noise on: each seed is another realization; calibrating on seeds (1, 2) takes both
    flights' statistics, so its threshold is the larger of the two single-seed ones."""
    noisy = scenario_mod.parse(scenario_mod.DEFAULT_SCENARIO.read_text()
                               + '\n[sensors.noise_std]\ntheta_rad = 2e-4\npsi_rad = 2e-4\nq_radps = 2e-4\n')
    sc = dataclasses.replace(noisy, duration_s=40.0)
    one, two = (calibration.calibrate(dataclasses.replace(sc, seed=s), rescale=False) for s in (1, 2))
    both = calibration.calibrate(sc, rescale=False, seeds=(1, 2))
    assert one.healthy_threshold != two.healthy_threshold
    assert both.healthy_threshold == pytest.approx(max(one.healthy_threshold, two.healthy_threshold))
    assert len(both.healthy_statistic) == len(one.healthy_statistic) + len(two.healthy_statistic)
