"""The §7.3 MRAC core alone on the linearized GTM (no bus)."""


import numpy as np
import pytest

from fcc_service import design
from ftc_aircraft import conditions
from fcc_service.mrac import DiscreteMRAC, MracConfig
from plant_service import linear_gtm as lg
from plant_service.faults import ActiveFaults

T = 0.02
NOMINAL = lg.discrete(lg.HEALTHY, T)
C = lg.OUTPUT_MATRIX
AMPLITUDE = np.array([4 * np.pi / 180, 8 * np.pi / 180])


def case_one(t):
    """§7.4.2 case I reference r(kT) [rad]."""
    return np.array([4 * np.pi / 180 * np.sin(0.1 * t), -8 * np.pi / 180 * np.sin(0.15 * t)])


def fly(damage_at_s, duration_s=120.0, config=None):
    ctl = DiscreteMRAC(NOMINAL.A, NOMINAL.B, C, [-1, 1], config)
    model = lg.LinearGTM(T)
    x = model.initial_state()
    errors, norms = [], []
    for k in range(int(round(duration_s / T))):
        t = k * T
        step = ctl.step(x[:9] - lg.X0, case_one(t))
        errors.append(step.e)
        norms.append(ctl.parameter_norms()["theta_norm"])
        damaged = damage_at_s is not None and t >= damage_at_s
        x = model.step(x, lg.U0 + step.du, ActiveFaults(lg.WING_TIP_DAMAGE if damaged else lg.HEALTHY))
    return np.array(errors), np.array(norms), ctl


def rms(e):
    return np.sqrt(np.mean(e ** 2, axis=0))


@pytest.mark.parametrize("damage_at_s", [None, 30.0])
def test_tracking_error_below_one_percent_of_reference(damage_at_s):
    errors, norms, ctl = fly(damage_at_s)
    last_30s = errors[-int(30 / T):]
    assert np.all(rms(last_30s) < 0.01 * AMPLITUDE)
    if damage_at_s is not None:          # before the damage too (after the first 10 s)
        assert np.all(rms(errors[int(10 / T):int(30 / T)]) < 0.01 * AMPLITUDE)
    nominal_norm = np.linalg.norm(ctl.nominal.theta)
    assert np.all(np.isfinite(norms)) and norms.max() < 2 * nominal_norm     # parameters bounded


def test_adaptation_is_what_tracks_after_damage():
    """With the adaptive laws switched off (Θ frozen at 0.8 × nominal) the error is far larger."""
    errors, _, _ = fly(30.0)
    frozen = DiscreteMRAC(NOMINAL.A, NOMINAL.B, C, [-1, 1])
    frozen.Ds = frozen.Ds * 0
    frozen.Gamma = frozen.Gamma * 0
    frozen.Gamma_theta = [g * 0 for g in frozen.Gamma_theta]
    model = lg.LinearGTM(T)
    x, e_frozen = model.initial_state(), []
    for k in range(int(120 / T)):
        step = frozen.step(x[:9] - lg.X0, case_one(k * T))
        e_frozen.append(step.e)
        x = model.step(x, lg.U0 + step.du, ActiveFaults(lg.WING_TIP_DAMAGE if k * T >= 30 else lg.HEALTHY))
    assert np.all(rms(np.array(e_frozen)[-1500:]) > 10 * rms(errors[-1500:]))


def test_nominal_gains_match_the_reference_model():
    """C(zI − A − BK1*ᵀ)⁻¹BK2* = 1/z (7.3.2): C(A + BK1*ᵀ) = −aC and CBK2* = I."""
    Ds = np.diag([-1000.0, -1000.0])
    g = design.matching_gains(NOMINAL.A, NOMINAL.B, C, [0.0, 0.0], Ds)
    K1T = g.theta[:9].T
    K2 = g.theta[9:11].T
    np.testing.assert_allclose(C @ (NOMINAL.A + NOMINAL.B @ K1T), 0, atol=1e-9)
    np.testing.assert_allclose(C @ NOMINAL.B @ K2, np.eye(2), atol=1e-9)


def test_lds_decomposition_reconstructs_kp():
    kp = np.array([[-1.06854, -0.01648], [0.03191, -0.61259]])      # CA2B2, docs/theory.md, T17
    signs = design.ds_signs(conditions.leading_minor_signs(kp))
    assert signs == [-1, -1]                                        # Ds = diag{−30, −30} of §3.5
    Ds = np.diag([-30.0, -30.0])
    Ls, S = design.lds(kp, Ds)
    np.testing.assert_allclose(S, [[0.035618, 0.000549], [0.000549, 0.020444]], atol=2e-6)   # S11.2
    np.testing.assert_allclose(Ls @ Ds @ S, kp, atol=1e-12)
    np.testing.assert_allclose(S, S.T, atol=1e-12)
    assert np.all(np.linalg.eigvalsh(S) > 0) and Ls[0, 1] == 0 and np.allclose(np.diag(Ls), 1)
    assert conditions.leading_minor_signs(kp) == [-1, 1]


def test_kp_of_sampled_model_matches_ALGORITHMS_derived_value():
    kp = conditions.high_frequency_gain(NOMINAL.A, NOMINAL.B, C)
    np.testing.assert_allclose(np.diag(kp), [-2.1020e-4, -1.1767e-4], rtol=1e-3)


@pytest.mark.parametrize("config, condition", [
    (MracConfig(Gamma=((2.5, 0.0), (0.0, 1.0))), "0 < Γ < 2I"),
    (MracConfig(Gamma_theta=2.0), "Γθ2"),
    (MracConfig(gamma_fraction=3.0), "Ds S Ds"),
    (MracConfig(Gamma=((1.0, 0.5), (0.2, 1.0))), "symmetric"),
    (MracConfig(a=(1.2, 0.0)), "|ai| < 1"),
])
def test_bad_gains_are_refused_at_start_up(config, condition):
    with pytest.raises(design.DesignError, match=condition.replace("|", r"\|").replace("(", r"\(")):
        DiscreteMRAC(NOMINAL.A, NOMINAL.B, C, [-1, 1], config)


def test_sign_assumption_that_contradicts_design_info_is_refused():
    with pytest.raises(design.DesignError, match="A4"):
        DiscreteMRAC(NOMINAL.A, NOMINAL.B, C, [1, 1])
    with pytest.raises(design.DesignError, match="A4"):
        design.check_sign_assumption(np.diag([30.0, 30.0]), [-1, 1])
