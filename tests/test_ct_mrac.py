"""The continuous-time MRAC of chapters 3-4 (fcc_service.ct_mrac): its design against the numbers
derived from (4.4.1) (docs/theory.md, T6), and the chapter-4 simulation study on the linearised
GTM of (4.4.1) (§4.4.1, Figs. 4.2-4.3): Δy tracks Δym before and after the wing-tip damage."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from fcc_service import ct_mrac, design
from fcc_service.controller import FlightController, LoopConfig
from fcc_service.parameters import Parameters
from fcc_service.sensor_mrac import SensorCompensatingMRAC
from ftc_stack import scenario as scenario_mod
from plant_service import linear_gtm as lg
from plant_service.trim import operating_point

C = lg.OUTPUT_MATRIX
HEALTHY, DAMAGED = lg.continuous(lg.HEALTHY), lg.continuous(lg.WING_TIP_DAMAGE)


def _controller(period_s: float, **cfg) -> ct_mrac.ContinuousMRAC:
    signs = ct_mrac.check(HEALTHY.A, HEALTHY.B, C).minor_signs
    return ct_mrac.ContinuousMRAC(HEALTHY.A, HEALTHY.B, C, period_s, signs, ct_mrac.ContinuousMracConfig(**cfg))


def test_design_matches_the_gains_derived_from_4_4_1():
    report = ct_mrac.check(HEALTHY.A, HEALTHY.B, C)
    assert report.ok and report.relative_degrees == [2, 2] and report.minor_signs == [-1, 1]   # (4.4.4)
    np.testing.assert_allclose(report.kp, [[-1.086, 0.0], [0.0, -0.596]], atol=1e-3)               # (4.4.2)
    ctl = _controller(0.02)
    np.testing.assert_allclose(np.diag(ctl.Ds), [-30.0, -30.0])
    K1T, K2 = ctl.nominal.theta[:9].T, ctl.nominal.theta[9:11].T
    np.testing.assert_allclose(K2, [[-0.920810, -0.000184], [0.000335, -1.677036]], atol=2e-6)     # S3.10
    np.testing.assert_allclose(K1T[0, :4], [0.011971, -0.329558, -2.211786, 0.920810], atol=2e-6)
    np.testing.assert_allclose(K1T[1, 4:6], [0.459587, 0.529346], atol=2e-6)
    poles = np.linalg.eigvals(HEALTHY.A + HEALTHY.B @ K1T)
    assert np.sum(np.abs(poles + 1.0) < 1e-3) == 4            # ξm = (s+1)² per channel, the rest the zeros
    rest = poles[np.abs(poles + 1.0) >= 1e-3]
    assert rest.size == report.zeros.size == 5
    assert all(np.abs(rest - z).min() < 1e-6 for z in report.zeros)   # −6.6916, −3.1006, −0.3267 ± 1.5965j, −0.0615


def test_the_continuous_model_is_recovered_from_its_zero_order_hold_sampling():
    sampled = lg.discrete(lg.HEALTHY, 0.02)
    A, B = ct_mrac.from_sampled(sampled.A, sampled.B, 0.02)
    np.testing.assert_allclose(A, HEALTHY.A, atol=1e-10)
    np.testing.assert_allclose(B, HEALTHY.B, atol=1e-10)


def _fly(reference, damage_s: float, duration_s: float, period_s: float = 0.02):
    """The chapter's study: the linear plant (4.4.1) switched from (A1, B1) to (A2, B2, f0) at
    damage_s, ZOH-sampled at the controller's period."""
    ctl = _controller(period_s)
    x = np.zeros(9)
    t = np.arange(int(round(duration_s / period_s))) * period_s
    e, du = np.zeros((t.size, 2)), np.zeros((t.size, 2))
    for k, tk in enumerate(t):
        step = ctl.step(x, reference(tk))
        plant = lg.discrete(lg.WING_TIP_DAMAGE if tk >= damage_s else lg.HEALTHY, period_s)
        x = plant.A @ x + plant.B @ step.du + plant.f0
        e[k], du[k] = step.e, step.du
    return t, np.degrees(np.abs(e)), np.abs(du), ctl


@pytest.mark.slow
def test_chapter_4_constant_reference_tracks_before_and_after_the_wing_tip_damage():
    """§4.4.1, Fig. 4.2: r1 = [8π/180, 15π/180] rad, damage at 200 s."""
    r1 = np.array([8.0, 15.0]) * np.pi / 180
    t, e_deg, du, ctl = _fly(lambda _t: r1, damage_s=200.0, duration_s=400.0)
    before, after = (t >= 150) & (t < 200), t >= 350
    assert e_deg[before].max() < 1e-4                          # converged on the healthy model
    assert e_deg[(t >= 200) & (t < 250)].max() > 1.0           # the damage is felt (not a trivial run)
    assert e_deg[after].max() < 1e-2                           # and tracked again: e → 0
    assert np.all(np.isfinite(ctl.Theta)) and du[after].max() < 5.0    # bounded signals, bounded gains
    assert abs(ctl.Theta[-1]).max() > 1e-4                     # k3 has moved to absorb f0 (4.3.3)


@pytest.mark.slow
def test_chapter_4_sinusoidal_reference_tracks_after_the_damage():
    """§4.4.1, Fig. 4.3: r2 = [8π/180 sin(0.015t), 8π/180 sin(0.015t)] rad, damage at 500 s."""
    t, e_deg, du, _ = _fly(lambda tk: np.full(2, 8 * np.pi / 180 * np.sin(0.015 * tk)), damage_s=500.0,
                           duration_s=800.0)
    # tracking, not convergence of Θ: without persistent excitation k3 drifts, and |e| bumps to
    # ≈ 0.6° where r crosses zero (ω ≈ [0, 0, 1] there) before settling again
    assert e_deg[(t >= 300) & (t < 400)].max() < 1e-2
    assert e_deg[(t >= 500) & (t < 550)].max() > 1.0          # the damage is felt
    assert e_deg[t >= 700].max() < 5e-2                       # and tracked again
    assert du[t >= 700].max() < 5.0


def test_without_adaptation_the_nominal_gains_lose_the_damaged_plant():
    """What the adaptive laws are for: the fixed nominal controller (adapt = false, Θ = Θ*) is
    unstable on (A2, B2) (an eigenvalue near +2.4 /s)."""
    ctl = _controller(0.02, adapt=False, init_fraction=1.0)
    poles = np.linalg.eigvals(DAMAGED.A + DAMAGED.B @ ctl.nominal.theta[:9].T)
    assert poles.real.max() > 1.0


def test_refuses_a_design_whose_conditions_fail():
    flipped = -C                                               # same zeros, Kp's minor signs (+, +)
    with pytest.raises(design.DesignError, match=r"\(A4\)"):
        ct_mrac.ContinuousMRAC(HEALTHY.A, HEALTHY.B, flipped, 0.02, [-1, 1])
    # G(s) = (s − 1)/(s² + s + 1): a zero at +1, (A1)
    A, B, Cz = np.array([[0.0, 1.0], [-1.0, -1.0]]), np.array([[0.0], [1.0]]), np.array([[-1.0, 1.0]])
    report = ct_mrac.check(A, B, Cz)
    assert any(p.startswith("(A1)") for p in report.problems), report.problems


def test_reengage_starts_with_zero_tracking_error():
    ctl = _controller(0.02)
    for _ in range(50):
        ctl.step(np.zeros(9), np.array([0.1, 0.1]))
    dx = np.zeros(9)
    dx[3], dx[8] = 0.05, -0.02                                 # θ, ψ away from the reference
    ctl.reengage(C @ dx)
    step = ctl.step(dx, np.zeros(2))
    np.testing.assert_allclose(step.e, 0.0, atol=1e-12)


@pytest.mark.parametrize("law, table, core, gain", [
    ("continuous", "{ h_pole = 6.0 }", ct_mrac.ContinuousMRAC, "Ds"),
    ("sensor", '{ h_pole = 6.0, known_signals = ["theta_rad:1"] }', SensorCompensatingMRAC, "Sp")])
def test_the_fcc_selects_a_continuous_law_from_the_scenario(law, table, core, gain):
    text = scenario_mod.variant_text(duration_s=40.0)
    settings = f'law = "{law}"\n{law} = {table}'
    sc = scenario_mod.parse(text.replace("[fcc]", f"[fcc]\n{settings}") if "[fcc]" in text
                            else text + f"\n[fcc]\n{settings}\n")
    assert sc.loop.law == law and getattr(sc.loop, law).h_pole == 6.0
    op = operating_point(lg.LinearGTM(sc.period_s))
    ctl = FlightController(op, sc.loop, sc.fcc)
    assert isinstance(ctl.mrac, core) and ctl.delay_samples == 0
    params = Parameters(ctl)                                  # the operator's tunables for this law
    assert "FTC_DEADZONE" not in params.names and params.set("FTC_GAMMA_SCL", 0.5) is None
    np.testing.assert_allclose(getattr(ctl.mrac, gain), 0.5 * getattr(ctl.mrac, f"{gain}_design"))
    if law == "continuous":
        np.testing.assert_allclose(np.diag(ctl.mrac.Ds), [-15.0, -15.0])
    else:                                                      # chapter 6 compensates state sensors only
        with pytest.raises(design.DesignError, match="not a measured state"):
            FlightController(op, replace(sc.loop, outputs=("theta_rad + 0.3*q_radps", "psi_rad")), sc.fcc)
    with pytest.raises(scenario_mod.ScenarioError, match="fcc.law"):
        scenario_mod.parse(text + '\n[fcc]\nlaw = "fuzzy"\n' if "[fcc]" not in text
                           else text.replace("[fcc]", '[fcc]\nlaw = "fuzzy"'))
    with pytest.raises(design.DesignError, match="fcc.law"):
        FlightController(op, LoopConfig(law="fuzzy"), sc.fcc)
