"""Chapter 8's adaptive SJA-inverse MRAC (fcc_service.sja_mrac) on a stand-in for §8.3's study.

§8.3 flies an ICE aircraft's lateral model whose matrices, SJA parameters and gains are not printed
(ALGORITHMS.md S7.8: text silent). The stand-in is the chapter-4 model (4.4.1) with both inputs
produced by SJAs, u_i = θ*_i2 − θ*_i1 / v_i, θ*_1 = [4, 3], θ*_2 = [5, 4] (deg, deg·V²): each input
reaches at most θ*_i2. The controller starts from θ_N(0) = [[3, 4], [2.4, 3.2]] (25 % and 20 % low),
with §8.3's references: (i) constant, (ii) sinusoidal with periods of 100 s and 110 s. Pitch uses
chapter 5's reference model (s+2)² (5.4.1), as the chapter-5 stand-in does; §8.3's (s+1)² leaves
1.3° of pitch error after 400 s here."""

from __future__ import annotations

import numpy as np
import pytest

from fcc_service import design, sja_mrac
from plant_service import linear_gtm as lg
from plant_service.sampling import zoh

C = lg.OUTPUT_MATRIX
HEALTHY = lg.continuous(lg.HEALTHY)
THETA1, THETA2 = np.array([4.0, 3.0]), np.array([5.0, 4.0])
TRUE_INVERSE = ((4.0, 5.0), (3.0, 4.0))
LOW_INVERSE = ((3.0, 4.0), (2.4, 3.2))
PERIOD_S = 0.02


def constant(_t):
    return np.radians([8.0, 15.0])


def sinusoid(t):
    return np.radians([8.0 * np.sin(np.pi * t / 50), 15.0 * np.sin(np.pi * t / 55)])


def fly(theta_n0, reference, duration_s: float, adapt: bool = True):
    cfg = sja_mrac.SjaMracConfig(a=(2.0, 1.0), theta_n0=theta_n0, gamma_phi=1000.0, gamma_theta=300.0,
                                 gamma_d=300.0, adapt=adapt)
    ctl = sja_mrac.SjaCompensatingMRAC(HEALTHY.A, HEALTHY.B, C, PERIOD_S, cfg)
    Ad, Bu = zoh(HEALTHY.A, HEALTHY.B, PERIOD_S)
    t = np.arange(int(round(duration_s / PERIOD_S))) * PERIOD_S
    x, e_deg, theta1_low = np.zeros(9), np.zeros((t.size, 2)), np.inf
    for k, tk in enumerate(t):
        v, e, _ = ctl.step(x, reference(tk))
        x = Ad @ x + Bu @ sja_mrac.sja(THETA1, THETA2, v)
        e_deg[k] = np.degrees(np.abs(e))
        theta1_low = min(theta1_low, *(p[0] for p in ctl.phi))
    return t, e_deg, ctl, theta1_low


def test_the_inverse_cancels_the_sja_and_the_regressor_identity_holds():
    """With θ_N = θ*: φ_iᵀχ_i = θ_Niᵀω_Ni + ud_i = 0 (the inverse realises ud exactly, (8.1.14)), and
    the nominal output-feedback gains track (8.2.1)."""
    t, e_deg, ctl, _ = fly(TRUE_INVERSE, constant, 40.0, adapt=False)
    assert e_deg[t >= 30].max() < 0.1 and ctl.saturated_samples == 0
    fresh = sja_mrac.SjaCompensatingMRAC(HEALTHY.A, HEALTHY.B, C, PERIOD_S, ctl.cfg)
    omega = np.concatenate([np.zeros(fresh.dim_omega - 2), np.radians([1.0, 1.0])])   # at rest, r = 1°
    v, _, chis = fresh._controls(omega)
    assert fresh.saturated_samples == 0 and np.all(v > 0)
    for phi, chi in zip(fresh.phi, chis):
        assert abs(phi @ chi) < 1e-12


def test_a_wrong_inverse_without_adaptation_loses_the_heading():
    t, e_deg, ctl, _ = fly(LOW_INVERSE, constant, 80.0, adapt=False)
    assert e_deg[t >= 40, 1].max() > 100.0 and ctl.saturated_samples > 0


@pytest.mark.parametrize("reference, bound_deg", [(constant, 0.01), (sinusoid, 0.1)])
def test_the_adaptive_inverse_recovers_tracking(reference, bound_deg):
    """Thm 8.2.1 / Cor. 8.2.1 (d_N ≡ 0 for the exact SJA parametrisation): bounded, e → 0. θ_N need
    not converge to θ* (the text's remark on Fig. 8.3): it does not here; the projection holds
    θ_i1 ≥ theta1_min throughout."""
    t, e_deg, ctl, theta1_low = fly(LOW_INVERSE, reference, 400.0)
    assert e_deg[t < 50].max() > 1.0                            # the wrong inverse is felt
    assert e_deg[t >= 350].max() < bound_deg
    theta_n = np.array([p[:2] for p in ctl.phi])
    assert np.abs(theta_n - np.array(TRUE_INVERSE)).max() > 0.1
    assert theta1_low >= ctl.cfg.theta1_min and ctl.saturated_samples > 0


def test_the_design_is_checked():
    with pytest.raises(design.DesignError, match="theta_n0"):
        sja_mrac.SjaCompensatingMRAC(HEALTHY.A, HEALTHY.B, C, PERIOD_S,
                                     sja_mrac.SjaMracConfig(theta_n0=((0.0, 1.0), (1.0, 1.0))))
    with pytest.raises(design.DesignError, match=r"\(A4\)|\(A1\)|\(A3\)"):
        sja_mrac.SjaCompensatingMRAC(HEALTHY.A, HEALTHY.B[:, :1], C, PERIOD_S)
