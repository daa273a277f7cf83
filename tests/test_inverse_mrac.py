"""Chapter 8's adaptive-inverse MRAC (fcc_service.inverse_mrac): the SJA on a stand-in for §8.3's study,
then the dead-zone (which the text only cites).

§8.3 flies an ICE aircraft's lateral model whose matrices, SJA parameters and gains are not printed
(docs/theory.md, T9: text silent). The stand-in is the chapter-4 model (4.4.1) with both inputs
produced by SJAs, u_i = θ*_i2 − θ*_i1 / v_i, θ*_1 = [4, 3], θ*_2 = [5, 4] (deg, deg·V²): each input
reaches at most θ*_i2. The controller starts from θ_N(0) = [[3, 4], [2.4, 3.2]] (25 % and 20 % low),
with §8.3's references: (i) constant, (ii) sinusoidal with periods of 100 s and 110 s. Pitch uses
chapter 5's reference model (s+2)² (5.4.1), as the chapter-5 stand-in does; §8.3's (s+1)² leaves
1.3° of pitch error after 400 s here."""

from __future__ import annotations

import numpy as np
import pytest

from fcc_service import design, inverse_mrac
from plant_service import linear_gtm as lg
from plant_service.trim import operating_point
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
    cfg = inverse_mrac.InverseMracConfig(nonlinearity="sja", theta_n0=theta_n0, adapt=adapt)
    ctl = inverse_mrac.InverseCompensatingMRAC(HEALTHY.A, HEALTHY.B, C, PERIOD_S, cfg)
    Ad, Bu = zoh(HEALTHY.A, HEALTHY.B, PERIOD_S)
    t = np.arange(int(round(duration_s / PERIOD_S))) * PERIOD_S
    x, e_deg, theta1_low = np.zeros(9), np.zeros((t.size, 2)), np.inf
    for k, tk in enumerate(t):
        step = ctl.step(x, reference(tk))
        x = Ad @ x + Bu @ (THETA2 - THETA1 / step.du)                # the SJAs (8.1.13)
        e = step.e
        e_deg[k] = np.degrees(np.abs(e))
        theta1_low = min(theta1_low, *(p[0] for p in ctl.phi))
    return t, e_deg, ctl, theta1_low


def test_the_inverse_cancels_the_sja_and_the_regressor_identity_holds():
    """With θ_N = θ*: φ_iᵀχ_i = θ_Niᵀω_Ni + ud_i = 0 (the inverse realises ud exactly, (8.1.14)), and
    the nominal output-feedback gains track (8.2.1)."""
    t, e_deg, ctl, _ = fly(TRUE_INVERSE, constant, 40.0, adapt=False)
    assert e_deg[t >= 30].max() < 0.1 and ctl.saturated_samples == 0
    fresh = inverse_mrac.InverseCompensatingMRAC(HEALTHY.A, HEALTHY.B, C, PERIOD_S, ctl.cfg)
    omega = np.concatenate([np.zeros(fresh.dim_omega - 2), np.radians([1.0, 1.0])])   # at rest, r = 1°
    v, _, chis = fresh._controls(omega)
    assert fresh.saturated_samples == 0 and np.all(v > 0)
    for phi, chi in zip(fresh.phi, chis):
        assert abs(phi @ chi) < 1e-12


def test_a_wrong_inverse_without_adaptation_loses_the_heading():
    t, e_deg, ctl, _ = fly(LOW_INVERSE, constant, 80.0, adapt=False)
    assert e_deg[t >= 40, 1].max() > 100.0 and ctl.saturated_samples > 0


@pytest.mark.slow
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


DEAD_ZONES = ((1.0, 0.8, 1.0, -0.5), (1.0, 0.3, 1.0, -0.3))      # [m_r, m_r b_r, m_l, m_l b_l] per input
UNKNOWN_DEAD_ZONE = ((1.0, 0.0, 1.0, 0.0), (1.0, 0.0, 1.0, 0.0))


def fly_dead_zone(theta_n0, duration_s: float, adapt: bool = True):
    """(4.4.1) with a dead-zone on each input (elevator −0.5 … 0.8°, rudder ±0.3°, slopes 1), §8.3's
    sinusoidal reference (ii)."""
    cfg = inverse_mrac.InverseMracConfig(nonlinearity="dead_zone", theta_n0=theta_n0, adapt=adapt)
    ctl = inverse_mrac.InverseCompensatingMRAC(HEALTHY.A, HEALTHY.B, C, PERIOD_S, cfg)
    Ad, Bu = zoh(HEALTHY.A, HEALTHY.B, PERIOD_S)
    t = np.arange(int(round(duration_s / PERIOD_S))) * PERIOD_S
    x, e_deg = np.zeros(9), np.zeros((t.size, 2))
    for k, tk in enumerate(t):
        step = ctl.step(x, sinusoid(tk))
        u = [inverse_mrac.DeadZoneInverse.plant(np.array(z), v) for z, v in zip(DEAD_ZONES, step.du)]
        x = Ad @ x + Bu @ np.array(u)
        e_deg[k] = np.degrees(np.abs(step.e))
    return t, e_deg, ctl


def test_the_dead_zone_inverse_is_exact_with_the_true_break_points():
    t, e_deg, _ = fly_dead_zone(DEAD_ZONES, 100.0, adapt=False)
    assert e_deg[t >= 50].max() < 0.01


@pytest.mark.slow
def test_the_adaptive_dead_zone_inverse_halves_what_the_dead_zone_costs_but_does_not_remove_it():
    """Thm 8.2.1 bounds the mean-square error by d_N, which a dead-zone keeps nonzero while the
    break points are wrong; measured, not promised: from break points 0 the heading error falls 6×
    against the same law without an inverse (adaptation off), the pitch error only 10 %, and the
    break-point estimates are still far off after 300 s."""
    t, adaptive, ctl = fly_dead_zone(UNKNOWN_DEAD_ZONE, 300.0)
    _, uncompensated, _ = fly_dead_zone(UNKNOWN_DEAD_ZONE, 300.0, adapt=False)
    last = t >= 250
    worst, worst_off = adaptive[last].max(0), uncompensated[last].max(0)
    assert np.all(np.isfinite(adaptive)) and worst[1] < worst_off[1] / 3 and worst[0] < worst_off[0]
    assert worst.max() > 0.5                                     # not removed
    assert abs(ctl.phi[0][1] - DEAD_ZONES[0][1]) > 0.3           # elevator b_r: estimate still far from 0.8


TOY_MODE = np.array([[0.0, 1.0], [-2.0, -3.0]])                 # 1/((s+1)(s+2))
TOY_PLANTS = {
    "siso": (TOY_MODE, np.array([[0.0], [2.0]]), np.array([[1.0, 0.0]])),
    "coupled 2x2": (np.kron(np.eye(2), TOY_MODE), np.array([[0, 0], [2.0, 0.5], [0, 0], [0.4, 1.5]]),
                    np.array([[1.0, 0, 0, 0], [0, 0, 1.0, 0]])),
}


@pytest.mark.slow
@pytest.mark.parametrize("plant, break_point_tol", [("siso", 0.06), ("coupled 2x2", 0.2)])
def test_the_dead_zone_inverse_identifies_its_break_points_where_the_regressor_is_excited(plant, break_point_tol):
    """Is the slow identification above the law's or the implementation's? The same law on small
    plants built from 2/((s+1)(s+2)) (11, and 22 / 18, parameters per row instead of 52 / 48), one
    coupled through B, with the same dead-zones (−0.5 … 0.8 and ±0.3, slopes 1, break points unknown)
    and zero-mean multi-sines that drive v across the break points. In 400 s the slopes come within
    5 %, the break points within 0.06 (SISO: 1.05, 0.83, 1.02, −0.55) or 0.2 (2×2: the first input's
    b_l ends at −0.68, the others within 0.03), and the error falls 1.7–8×. So the implementation,
    coupling rows included, identifies when excited. On (4.4.1), a one-off run of the same law with
    a rich multi-sine for 900 s left the elevator's b_r at 0.10 of 0.8 and the rudder's at 0.18 of
    0.3: there the excitation is missing. Thm 8.2.1 promises boundedness, not convergence of θ_N."""
    A, B, C_toy = TOY_PLANTS[plant]
    M = C_toy.shape[0]
    cfg = inverse_mrac.InverseMracConfig(nonlinearity="dead_zone", a=(2.0,) * M, nu_bound=2,
                                         theta_n0=UNKNOWN_DEAD_ZONE[:M])
    ctl = inverse_mrac.InverseCompensatingMRAC(A, B, C_toy, PERIOD_S, cfg)
    Ad, Bu = zoh(A, B, PERIOD_S)
    t = np.arange(int(400 / PERIOD_S)) * PERIOD_S
    x, e = np.zeros(A.shape[0]), np.zeros((t.size, M))
    for k, tk in enumerate(t):
        r = 3.0 * np.array([np.sin(0.5 * tk) + 0.7 * np.sin(1.3 * tk + 1) + 0.4 * np.sin(2.9 * tk),
                            np.sin(0.43 * tk + 2) + 0.7 * np.sin(1.1 * tk) + 0.4 * np.sin(2.3 * tk + 1)])
        step = ctl.step(x, r[:M])
        u = [inverse_mrac.DeadZoneInverse.plant(np.array(z), v) for z, v in zip(DEAD_ZONES, step.du)]
        x = Ad @ x + Bu @ np.array(u)
        e[k] = np.abs(step.e)
    for phi, true in zip(ctl.phi, DEAD_ZONES):
        m_r, mb_r, m_l, mb_l = phi[:4]
        np.testing.assert_allclose([m_r, m_l], [true[0], true[2]], rtol=0.05)
        np.testing.assert_allclose([mb_r / m_r, mb_l / m_l], [true[1], true[3]], atol=break_point_tol)
    assert np.all(e[t >= 380].max(0) < e[(t >= 20) & (t < 40)].max(0) / 1.5)


def test_the_design_is_checked():
    with pytest.raises(design.DesignError, match="theta_n0"):
        inverse_mrac.InverseCompensatingMRAC(HEALTHY.A, HEALTHY.B, C, PERIOD_S,
                                             inverse_mrac.InverseMracConfig(nonlinearity="sja",
                                                                            theta_n0=((0.0, 1.0), (1.0, 1.0))))
    with pytest.raises(design.DesignError, match=r"\(A4\)|\(A1\)|\(A3\)"):
        inverse_mrac.InverseCompensatingMRAC(HEALTHY.A, HEALTHY.B[:, :1], C, PERIOD_S)


def test_the_fcc_flies_chapter_8_from_its_table():
    """fcc.law = "inverse" with [fcc.inverse]; the operator's FTC_GAMMA_SCL scales Γφ; the law
    pickles (the FCC's checkpoint)."""
    import pickle
    from fcc_service.controller import FlightController
    from fcc_service.parameters import Parameters
    from ftc_stack import scenario as scenario_mod
    text = scenario_mod.variant_text(duration_s=40.0)
    settings = ('law = "inverse"\n'
                'inverse = { gamma_phi = 200.0, theta_n0 = [[1.0, 0.1, 1.0, -0.1], [1.0, 0.0, 1.0, 0.0]] }')
    sc = scenario_mod.parse(text.replace("[fcc]", f"[fcc]\n{settings}") if "[fcc]" in text
                            else text + f"\n[fcc]\n{settings}\n")
    assert sc.loop.inverse.theta_n0 == ((1.0, 0.1, 1.0, -0.1), (1.0, 0.0, 1.0, 0.0))
    op = operating_point(lg.LinearGTM(sc.period_s))
    ctl = FlightController(op, sc.loop, sc.fcc)
    assert isinstance(ctl.mrac, inverse_mrac.InverseCompensatingMRAC) and ctl.delay_samples == 0
    assert Parameters(ctl).set("FTC_GAMMA_SCL", 0.5) is None and ctl.mrac.gamma_phi == 100.0
    step = ctl.step(op.x0, np.radians([1.0, 1.0]))
    assert all(np.isfinite(v) for v in step.commands.values())
    assert pickle.loads(pickle.dumps(ctl.mrac)).gamma_phi == 100.0
    with pytest.raises(scenario_mod.ScenarioError, match="fcc.inverse"):
        scenario_mod.parse(text + '\n[fcc]\ninverse = { theta_n0 = "none" }\n' if "[fcc]" not in text
                           else text.replace("[fcc]", '[fcc]\ninverse = { theta_n0 = "none" }'))
