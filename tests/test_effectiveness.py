"""The control-effectiveness monitor alone (pure logic, synthetic data with a known B entry)."""

import numpy as np
import pytest

from detector_service.config import DetectorConfig
from detector_service.core import DamageSettings
from detector_service.effectiveness import PRIMARY_AXIS, EffectivenessMonitor, EffectivenessSettings

T = 0.03
INPUTS = ("elevator_deg", "rudder_deg")


def config(**overrides) -> DetectorConfig:
    """overrides: fields of the effectiveness table."""
    fields = dict(ratio=(0.45, 0.45), window_s=10.0, persistence_s=1.0)
    return DetectorConfig(period_s=T, damage=DamageSettings(1.0, 1.0, settle_s=5.0), inputs=INPUTS,
                          effectiveness=EffectivenessSettings(**{**fields, **overrides}))


def fly(cfg, b_q_of_t, seconds=90.0, nan_at=()):
    """q(k+1) = 0.95 q(k) + 0.02 w(k) + b(t) δe(k) + noise, r(k+1) = 0.9 r(k) + 0.01 δr(k); other states white.
    Returns the monitor and the changes it reported, (time_s, surface, lost, fraction)."""
    rng = np.random.default_rng(4)
    nominal_B = np.zeros((9, 2))
    nominal_B[PRIMARY_AXIS["elevator_deg"], 0], nominal_B[PRIMARY_AXIS["rudder_deg"], 1] = 0.01, 0.01
    monitor = EffectivenessMonitor(INPUTS, nominal_B, cfg)
    x, changes = rng.normal(size=9), []
    for k in range(int(seconds / T)):
        u = rng.normal(size=2)
        if k in nan_at:
            x_sent = x.copy()
            x_sent[2] = np.nan
        else:
            x_sent = x
        changes += [(k * T, *c) for c in monitor.step(x_sent, u)]
        nxt = rng.normal(size=9)
        nxt[2] = 0.95 * x[2] + 0.02 * x[1] + b_q_of_t(k * T) * u[0] + 1e-4 * rng.normal()
        nxt[5] = 0.9 * x[5] + 0.01 * u[1] + 1e-4 * rng.normal()
        x = nxt
    return monitor, changes


def test_healthy_surfaces_are_never_declared_and_the_estimate_is_the_entry():
    monitor, changes = fly(config(), lambda t: 0.01)
    assert changes == []
    assert monitor.fraction["elevator_deg"] == pytest.approx(1.0, abs=0.05)
    assert monitor.fraction["rudder_deg"] == pytest.approx(1.0, abs=0.05)


def test_a_loss_is_declared_after_the_window_and_cleared_when_it_comes_back():
    monitor, changes = fly(config(), lambda t: 0.003 if 30.0 <= t < 60.0 else 0.01)
    assert [c[1:3] for c in changes] == [("elevator_deg", True), ("elevator_deg", False)]
    lost_at, back_at = changes[0][0], changes[1][0]
    assert 30.0 < lost_at <= 30.0 + 10.0 + 1.5          # within window + persistence (+ one refresh)
    assert 60.0 < back_at <= 60.0 + 10.0 + 1.5
    assert changes[0][3] < 0.45 < 0.8 < changes[1][3]


def test_the_baseline_scales_the_reference_entry():
    """An estimate that settles at 0.3 × the design entry in healthy flight (the GTM's elevator) is
    nominal with baseline 0.3, and a loss with baseline 1."""
    _, with_baseline = fly(config(baseline=(0.3, 1.0)), lambda t: 0.003)
    _, without = fly(config(), lambda t: 0.003)
    assert with_baseline == [] and without[0][1:3] == ("elevator_deg", True)


def test_a_non_finite_sample_is_counted_and_kept_out_of_the_window():
    monitor, changes = fly(config(), lambda t: 0.01, seconds=30.0, nan_at=(500, 501))
    assert monitor.rejected == 3 and changes == []        # two samples spoil three (x(k), x(k+1)) pairs
    assert np.isfinite(monitor.fraction["elevator_deg"])


@pytest.mark.parametrize("overrides, match", [
    (dict(inputs=("throttle_frac",)), "no primary axis"),
    (dict(inputs=("aileron_deg",)), "not among the detector's inputs"),
    (dict(baseline=(0.3,)), "needs 2 positive values"),
    (dict(ratio=(0.9, 0.4)), "0 < ratio < clear_ratio"),
    (dict(ratio=(0.4,)), "effectiveness.ratio needs 2 values"),
])
def test_bad_configurations_are_refused_naming_the_field(overrides, match):
    cfg = config(**overrides)
    with pytest.raises(ValueError, match=match):
        EffectivenessMonitor(INPUTS, np.ones((9, 2)), cfg)
