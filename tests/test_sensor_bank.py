"""Chapter-12 sensor-uncertainty detection alone (pure): dissertation §12.3 reproduced.

§12.3: the linearized longitudinal model x = [u_b ft/s, w_b ft/s, q deg/s, θ deg], u = elevator
(12.3.1)–(12.3.3), sensors (12.3.4) zx2 = kx2 x2 + bx2 sin t, zx4 = kx4 x4 + bx4 sin 2t, the others
exact. The text prints no numbers (docs/theory.md, T12): A, B are the longitudinal
block of the 90 kt GTM model of §4.4.1 with q, θ in deg; kx2 = 1.1, bx2 = 2 ft/s, kx4 = 0.9,
bx4 = 1 deg; sampled at T = 0.02 s. The self-stabilising controller of (12.2.9) is replaced by a
fixed LQR state feedback on the sensed states plus a reference and an input dither: the detectors
need only bounded signals (Prop. 12.2.1) and, for the "only if" part, excitation.
"""

import numpy as np
import pytest

import control
from detector_service.sensor_bank import KnownSignal, SensorBank, SensorBankConfig
from plant_service import linear_gtm
from plant_service.sampling import zoh

T_S = 0.02
TO_DEG = np.diag([1.0, 1.0, 180 / np.pi, 180 / np.pi])
A_DEG = TO_DEG @ linear_gtm.A1[:4, :4] @ np.linalg.inv(TO_DEG)
B_DEG = TO_DEG @ linear_gtm.B1[:4, :1]
AD, BD = zoh(A_DEG, B_DEG, T_S)
K_LQR = control.dlqr(AD, BD, np.diag([0.01, 0.01, 1.0, 10.0]), np.eye(1))[0]
GAINS = np.array([1.0, 1.1, 1.0, 0.9])
SIGNALS = {1: KnownSignal(1.0), 3: KnownSignal(2.0)}       # fx2 = sin t, fx4 = sin 2t


def config(channels=(1, 3), **kw):
    base = dict(period_s=T_S, state_scale=(1.0, 1.0, 1.0, 1.0), input_scale=(1.0,), signals=SIGNALS,
                channels=channels, max_faulty=2, window_samples=500, smoothing_samples=1, threshold=1e-4,
                fit_ratio=2.0, fit_floor=1e-6, persistence_samples=50, settle_samples=2500, mu=1.0, bias_gain=0.01,
                forgetting=0.999, states=(), inputs=())
    base.update(kw)
    return SensorBankConfig(**base)


def fly(cfg, bx2=2.0, bx4=1.0, seconds=200.0):
    """The closed loop with the biased sensors; returns the bank and its decisions (t, pattern)."""
    bank = SensorBank(AD, BD, cfg)
    x, decisions = np.zeros(4), []
    for k in range(int(seconds / T_S)):
        t = k * T_S
        z = GAINS * x + np.array([0.0, bx2 * np.sin(t), 0.0, bx4 * np.sin(2 * t)])
        r = 2.0 * np.sin(0.5 * t) + np.sin(1.7 * t) + 0.5 * np.sin(3.1 * t) + 0.7 * np.sin(0.23 * t)
        u = -K_LQR @ z + r + 0.5 * (np.sin(0.37 * t) + np.sin(1.13 * t) + np.sin(2.9 * t))
        d = bank.step(z, u)
        if d.changed:
            decisions.append((t, d.biased))
        x = AD @ x + BD @ u
    return bank, decisions


def test_section_12_3_residuals_follow_the_text_figures_12_1_to_12_4():
    """Bank (i)–(iv): bias-free ↛ 0, {2,4} → 0, {2} ↛ 0, {4} ↛ 0 (0-based: (), (1, 3), (1,), (3,))."""
    bank, decisions = fly(config())
    p = bank.residual_power()
    assert p[(1, 3)] < 1e-6 * p[()]                          # Fig. 12.2: converges to zero
    assert p[(1,)] > 0.02 * p[()] and p[(3,)] > 0.5 * p[()]  # Figs 12.3, 12.4: do not
    assert [d for _t, d in decisions] == [(1, 3)]             # both the 2nd and the 4th sensor, once


@pytest.mark.parametrize("bx2, bx4, pattern", [(2.0, 0.0, (1,)), (0.0, 1.0, (3,)), (0.0, 0.0, None)])
def test_the_truth_table_of_the_bank(bx2, bx4, pattern):
    """The other rows of the §12.3 truth table (docs/theory.md, T13): a bias on one sensor only is
    isolated to that sensor; none, with the gain uncertainties kx2, kx4 still there, raises nothing
    (the bias-free model absorbs Kx A Kx⁻¹)."""
    bank, decisions = fly(config(), bx2, bx4)
    assert [d for _t, d in decisions] == ([pattern] if pattern else [])
    if pattern is None:
        assert max(bank.residual_power().values()) < 1e-8


@pytest.mark.slow
def test_the_full_bank_of_every_pair_isolates_the_same_pattern():
    """Every pattern of at most two of the four sensors (11 models), the unsignalled sensors as
    constant-bias candidates: the isolated pattern is still exactly {2, 4}."""
    bank, decisions = fly(config(channels=()), seconds=150.0)
    assert len(bank.models) == 1 + 4 + 6
    assert [d for _t, d in decisions] == [(1, 3)]


def test_bad_sensor_bank_configurations_are_refused():
    import dataclasses
    from detector_service.config import DetectorConfig
    from detector_service.core import DamageSettings
    from detector_service.sensor_bank import SensorBankSettings, bank_for
    from plant_service.trim import operating_point
    op = operating_point(linear_gtm.LinearGTM(0.02))
    base = DetectorConfig(period_s=0.02, damage=DamageSettings(1.0, 1.0))
    assert bank_for(base, op) is None                                    # off without channels
    for bad in (dict(channels=("altitude",)),
                dict(channels=("w_b_ftps",), signal_radps=(1.0, 2.0)),
                dict(channels=("w_b_ftps",), mu=1e4),
                dict(channels=("w_b_ftps",), inputs=("aileron_deg",))):
        with pytest.raises(ValueError, match="sensor_bank"):
            bank_for(dataclasses.replace(base, sensor_bank=SensorBankSettings(**bad)), op)
    for bad in (dict(threshold=0.0), dict(fit_ratio=0.5), dict(channels=(9,)), dict(states=(0, 1), channels=(3,))):
        with pytest.raises(ValueError):
            SensorBank(AD, BD, config(**bad))
