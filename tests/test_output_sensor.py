"""The output-sensor check of dissertation §12.2.2.2 alone (pure), on the §12.3 loop.

The loop of tests/test_sensor_bank.py (the text's 4-state longitudinal model, LQR on exact state
sensors, a rich reference); the output is θ (deg), its sensor zy = ky θ + by fy(t) from 30 s. The
plant's order from the elevator to θ is 4.
"""

import dataclasses

import numpy as np
import pytest

from detector_service.config import DetectorConfig
from detector_service.core import DamageSettings
from detector_service.output_sensor import OutputSensorCheck, OutputSensorConfig, output_check_for
from detector_service.sensor_bank import KnownSignal
from tests.test_sensor_bank import AD, BD, K_LQR, T_S

ONSET_S = 30.0
CONFIG = OutputSensorConfig(period_s=T_S, order=4, input_scale=(1.0,), output_scale=1.0, signal=KnownSignal(2.0),
                            filter_tau_s=1.0, window_samples=500, threshold=1e-6, persistence_samples=600,
                            settle_samples=500, min_confidence=0.5)


def fly(cfg=CONFIG, ky=0.9, by=1.0, constant_deg=0.0, noise_deg=0.0, seconds=120.0, every=None):
    """The loop with the output sensor faulty from ONSET_S; the check's decisions (t, biased, onset
    t); with `every`, a non-finite reading that often (seconds)."""
    check, rng = OutputSensorCheck(cfg), np.random.default_rng(1)
    x, decisions = np.zeros(4), []
    for k in range(int(seconds / T_S)):
        t = k * T_S
        r = 2.0 * np.sin(0.5 * t) + np.sin(1.7 * t) + 0.5 * np.sin(3.1 * t) + 0.7 * np.sin(0.23 * t)
        u = -K_LQR @ x + r + 0.5 * (np.sin(0.37 * t) + np.sin(1.13 * t) + np.sin(2.9 * t))
        zy = x[3] + noise_deg * rng.standard_normal()
        if t >= ONSET_S:
            zy += (ky - 1.0) * x[3] + by * np.sin(2.0 * t) + constant_deg
        if every and k % int(every / T_S) == 7:
            zy = float("nan")
        d = check.step(zy, u)
        if d.changed:
            decisions.append((t, d.biased, None if d.onset_sample is None else d.onset_sample * T_S))
        x = AD @ x + BD @ u
    return check, decisions


def test_a_sinusoidal_output_bias_is_declared_once_after_the_onset():
    """(12.3.4)'s zx4 = 0.9 θ + 1° sin 2t as the output sensor: the bias-free model (12.2.41) cannot
    track it, the total model (12.2.37) can; declared once, with the onset estimated at it."""
    check, decisions = fly()
    assert len(decisions) == 1
    t, biased, onset = decisions[0]
    assert biased and ONSET_S < t < ONSET_S + 30.0 and abs(onset - ONSET_S) < 1.0
    assert check.confidence > 0.95 and check.explained > 1e2 * CONFIG.threshold


def test_a_gain_without_bias_and_a_healthy_sensor_raise_nothing():
    """zy = 0.9 θ: a gain only rescales θu, and the bias-free model tracks once the change has left
    the window; with no fault at all the two fits are equal to rounding."""
    assert fly(by=0.0)[1] == []
    check, decisions = fly(ky=1.0, by=0.0)
    assert decisions == [] and abs(check.explained) < 1e-20


def test_a_constant_output_bias_is_declared():
    """0.5° on zy: declared once, after the onset (the step's first window is partly absorbed, so the
    onset estimate is late: 49 s)."""
    _check, decisions = fly(ky=1.0, by=0.0, constant_deg=0.5, cfg=dataclasses.replace(CONFIG, signal=KnownSignal()))
    assert [(biased, ONSET_S <= onset < t) for t, biased, onset in decisions] == [(True, True)]


def test_two_orders_too_many_absorb_the_sinusoid_and_one_does_not():
    """With n + 2 filtered signals P(z)(z² − 2 cos(ωT) z + 1) zy is an exact bias-free relation: the
    bias is absorbed (internal model); with n + 1 it is still declared."""
    assert fly(cfg=dataclasses.replace(CONFIG, order=6))[1] == []
    assert [biased for _t, biased, _o in fly(cfg=dataclasses.replace(CONFIG, order=5))[1]] == [True]


def test_with_sensor_noise_the_bias_is_declared_and_nominal_flight_raises_nothing():
    """0.01° of noise on zy; the threshold 3e-4 is ~6 × the largest R of the noisy healthy and
    gain-only flights."""
    cfg = dataclasses.replace(CONFIG, threshold=3e-4)
    assert [biased for _t, biased, _o in fly(cfg=cfg, noise_deg=0.01)[1]] == [True]
    assert fly(cfg=cfg, noise_deg=0.01, by=0.0)[1] == []
    assert fly(cfg=cfg, noise_deg=0.01, ky=1.0, by=0.0)[1] == []


def test_non_finite_readings_are_counted_and_skipped():
    check, decisions = fly(every=3.0)
    assert check.rejected == 40 and [biased for _t, biased, _o in decisions] == [True]
    assert check.step(0.0, np.zeros(2)).changed is False and check.rejected == 41     # the wrong input width


@pytest.mark.parametrize("bad", [dict(order=0), dict(filter_tau_s=0.0), dict(output_scale=-1.0), dict(input_scale=()),
                                 dict(threshold=0.0), dict(min_confidence=1.0), dict(window_samples=0)])
def test_bad_configurations_are_refused(bad):
    with pytest.raises(ValueError, match="output-sensor check"):
        OutputSensorCheck(dataclasses.replace(CONFIG, **bad))


@pytest.mark.parametrize("field, value", [("order", 0), ("channel", "theta"), ("inputs", ("aileron_deg",))])
def test_a_detector_configuration_that_does_not_fit_names_the_field(field, value):
    base = DetectorConfig(period_s=T_S, damage=DamageSettings(1.0, 1.0)).with_settings(
        output_sensor={"channel": "theta_rad", "order": 4})
    assert output_check_for(base.with_settings(output_sensor={"channel": ""})) is None     # off
    assert output_check_for(base)[1:] == (3, (0, 1))           # θ, the detector's two inputs
    with pytest.raises(ValueError, match=field):
        output_check_for(base.with_settings(output_sensor={field: value}))
