"""The sensor-uncertainty compensating MRAC of chapter 6 (fcc_service.sensor_mrac) on the model
the chapter uses: the linearised GTM lateral model at 70 kt (6.3.1) with the sensor faults (6.3.2)
(§6.3): its design numbers, the Lyapunov function (6.2.27) along the sampled run, Thm 6.2.1's
bounded signals and ŷ − ym → 0, and the true error against fixed nominal gains."""

from __future__ import annotations

import pickle

import numpy as np
import pytest
from scipy import linalg

from fcc_service import ct_mrac, design
from fcc_service.sensor_mrac import SensorCompensatingMRAC, SensorMracConfig

A = np.array([[-0.5395, 11.5510, -117.4354, 32.0436], [-0.5955, -4.8871, 2.0548, 0.0],
              [0.2076, -0.2891, -1.3130, 0.0], [0.0, 1.0, 0.0903, 0.0]])                   # (6.3.1)
B = np.array([[-0.0431, 0.3774], [-0.5705, 0.2181], [-0.0045, -0.3569], [0.0, 0.0]])
C = np.array([[1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]])                                # y = [vb, φ]
STATES = ("v_b_ftps", "p_radps", "r_radps", "phi_rad")
KNOWN_SIGNALS = ("v_b_ftps:1", "phi_rad:sin:0.03")          # the known signals of (6.3.2)
PERIOD_S = 0.02
# sensor inverse x = Θx*ᵀ ψx of (6.3.2) (6.2.1)-(6.2.2), and θ*yi of (6.3.3) (6.2.10)
THETA_X_STAR = linalg.block_diag([1 / 0.9, -0.2 / 0.9], [1 / 0.9], [1.0], [1 / 0.9, -0.01 / 0.9])
THETA_Y_STAR = [np.array([1 / 0.9, -0.2 / 0.9]), np.array([1 / 0.9, -0.01 / 0.9])]


def _sensors(x, t_s):
    """(6.3.2): z_x1 = 0.9 x1 + 0.2, z_x2 = 0.9 x2, z_x3 = x3, z_x4 = 0.9 x4 + 0.01 sin(0.03 t)."""
    return np.array([0.9 * x[0] + 0.2, 0.9 * x[1], x[2], 0.9 * x[3] + 0.01 * np.sin(0.03 * t_s)])


def _controller(**cfg) -> SensorCompensatingMRAC:
    return SensorCompensatingMRAC(A, B, C, PERIOD_S, STATES, SensorMracConfig(known_signals=KNOWN_SIGNALS, **cfg))


def _lyapunov(ctl, theta_star, gamma_p) -> float:
    """(6.2.27) with Γ = Γyi = I (§6.3)."""
    psi_err, theta_err = ctl.Psi - ctl.kp, ctl.Theta - theta_star
    return 0.5 * (np.trace(psi_err.T @ psi_err) + np.trace(theta_err @ gamma_p @ theta_err.T)
                  + sum((th - star) @ (th - star) for th, star in zip(ctl.theta_y, THETA_Y_STAR)))


def _fly(ctl, reference, duration_s: float, theta_star=None):
    """The plant (6.3.1) ZOH-sampled at PERIOD_S, read through the faulty sensors (6.3.2)."""
    aug = linalg.expm(np.block([[A, B], [np.zeros((2, 6))]]) * PERIOD_S)
    Ad, Bd = aug[:4, :4], aug[:4, 4:]
    t = np.arange(int(round(duration_s / PERIOD_S))) * PERIOD_S
    e_true, e_hat, theta_ky = (np.zeros((t.size, 2)) for _ in range(3))
    lyapunov = np.zeros(t.size)
    x = np.zeros(4)
    for k, tk in enumerate(t):
        if theta_star is not None:
            lyapunov[k] = _lyapunov(ctl, theta_star, np.diag([0.2, 0.1]))
        step = ctl.step(_sensors(x, tk), reference(tk))
        e_true[k], e_hat[k] = C @ x - step.ym, step.e
        theta_ky[k] = [th[0] for th in ctl.theta_y]
        x = Ad @ x + Bd @ step.du
    return t, np.abs(e_true), np.abs(e_hat), theta_ky, lyapunov


def _star(ctl):
    """Θ* = [Kx*ᵀ, K2*]ᵀ with Kx*ᵀ = K1*ᵀ Θx*ᵀ (Remark 6.2.2), from the controller's nominal gains."""
    K1T = ctl.Theta[[0, 2, 3, 4]].T / 0.8            # z columns of the ideal-sensor start, un-scaled
    return np.hstack([K1T @ THETA_X_STAR, ctl.Theta[6:].T / 0.8]).T


def test_design_matches_section_6_3():
    ctl = _controller()
    report = ct_mrac.check(A, B, C)
    assert report.ok and report.relative_degrees == [1, 2]                     # ξm = diag{s+1, (s+1)²}
    np.testing.assert_allclose(report.zeros, [-118.33], atol=5e-3)              # "z = −118.33"
    np.testing.assert_allclose(ctl.kp, [[-0.0431, 0.3774], [-0.5709, 0.1859]], atol=1e-4)      # (6.3.4)
    np.testing.assert_allclose(ctl.Sp, [[-0.2155, -2.8545], [3.7740, 1.8590]], atol=1e-3)       # (6.3.5)
    star = _star(ctl)                                                           # docs/theory.md, T15
    np.testing.assert_allclose(star[:6].T, [[-1.62429, 0.32486, -17.38821, 109.07182, -29.87940, 0.29879],
                                            [-1.54126, 0.30825, -35.99331, 323.62585, -97.75252, 0.97753]],
                               atol=1e-4)
    np.testing.assert_allclose(star[6:].T, [[0.89599, -1.81924], [2.75203, -0.20776]], atol=1e-5)
    K1T = ctl.Theta[[0, 2, 3, 4]].T / 0.8
    poles = np.sort_complex(np.linalg.eigvals(A + B @ K1T))
    np.testing.assert_allclose(poles.real, [-118.33, -1.0, -1.0, -1.0], atol=2e-2)
    assert ctl.theta_y[0][0] == ctl.theta_y[1][0] == 1.2                        # θky(0) of §6.3
    resumed = pickle.loads(pickle.dumps(ctl))                                   # the FCC's checkpoint
    np.testing.assert_array_equal(resumed.step(np.ones(4), np.ones(2)).du, ctl.step(np.ones(4), np.ones(2)).du)
    with pytest.raises(design.DesignError, match="not a measured state"):
        SensorCompensatingMRAC(A, B, np.array([[1.0, 0, 0, 0], [0, 0.5, 0, 1.0]]), PERIOD_S, STATES)
    with pytest.raises(design.DesignError, match="known-signal"):
        SensorCompensatingMRAC(A, B, C, PERIOD_S, STATES, SensorMracConfig(known_signals=("v_b_ftps:sin:fast",)))
    with pytest.raises(design.DesignError, match="unknown state"):
        SensorCompensatingMRAC(A, B, C, PERIOD_S, STATES, SensorMracConfig(known_signals=("w_b_ftps:1",)))


@pytest.mark.slow
def test_case_1_lyapunov_decreases_and_the_compensated_output_tracks():
    """§6.3 Case I, r = [5, 0.1]: V of (6.2.27) never increases (6.2.28), ŷ − ym becomes small,
    the true error settles at "small values" (the text's words) and beats fixed nominal gains."""
    ctl = _controller()
    t, e_true, e_hat, theta_ky, V = _fly(ctl, lambda _t: np.array([5.0, 0.1]), 300.0, theta_star=_star(ctl))
    assert np.diff(V).max() < 1e-9 * V[0] and V[-1] < V[0]                     # (6.2.28): V̇ = −ε̃ᵀε̃/m² ≤ 0
    first, last = t < 100, t >= 200
    assert np.all(e_hat[last].max(axis=0) < [0.03, 0.006])                      # ft/s, rad (0.4, 0.3 at start)
    assert np.all(e_hat[last].max(axis=0) < 0.1 * e_hat[first].max(axis=0))
    assert np.all(e_true[last].max(axis=0) < [0.5, 0.03])                       # measured 0.38 ft/s, 0.019 rad
    assert theta_ky.min() >= 1.0                                                # the projection bound θ⁰ky
    # the same start without adaptation (the full nominal gains place a pole at −118.33 /s, beyond
    # what a 0.02 s zero-order-hold loop can hold: |1 − 118.33 T| > 1 - they diverge here)
    fixed = _controller(adapt=False)
    _, e_fixed, *_ = _fly(fixed, lambda _t: np.array([5.0, 0.1]), 300.0)
    assert np.all(e_true[last].max(axis=0) < 0.5 * e_fixed[last].max(axis=0))  # compensation pays


@pytest.mark.slow
def test_constant_biases_only_the_compensated_error_converges_to_zero():
    """Thm 6.2.1 with the sinusoidal fault removed (known signals then constant): ŷ − ym → 0."""
    ctl = SensorCompensatingMRAC(A, B, C, PERIOD_S, STATES, SensorMracConfig(known_signals=("v_b_ftps:1",)))
    aug = linalg.expm(np.block([[A, B], [np.zeros((2, 6))]]) * PERIOD_S)
    x, worst = np.zeros(4), 0.0
    for k in range(int(200 / PERIOD_S)):
        z = np.array([0.9 * x[0] + 0.2, 0.9 * x[1], x[2], 0.9 * x[3]])
        step = ctl.step(z, np.array([5.0, 0.1]))
        x = aug[:4, :4] @ x + aug[:4, 4:] @ step.du
        worst = np.abs(step.e).max() if k * PERIOD_S >= 150 else worst
    assert worst < 1e-8


@pytest.mark.slow
def test_case_2_bounded_with_a_slow_reference_and_the_projection_holds():
    """§6.3 Case II, r = [5 sin(0.01t), 0.1 sin(0.01t)]; and θky(0) = θ⁰ = 1: the projection keeps
    θky ≥ θ⁰ where the unprojected law (θ⁰ = 0.01) goes below it."""
    reference = lambda tk: np.array([5.0, 0.1]) * np.sin(0.01 * tk)            # noqa: E731
    t, e_true, e_hat, theta_ky, _ = _fly(_controller(), reference, 300.0)
    assert np.all(e_hat[t >= 100].max(axis=0) < [0.05, 0.02])                   # vs amplitudes 5, 0.1
    assert np.all(e_true[t >= 100].max(axis=0) < [0.5, 0.05])
    _, _, _, projected, _ = _fly(_controller(theta_ky0=1.0), lambda _t: np.array([5.0, 0.1]), 100.0)
    _, _, _, free, _ = _fly(_controller(theta_ky0=1.0, theta_ky_lower=0.01), lambda _t: np.array([5.0, 0.1]), 100.0)
    assert projected.min() == 1.0 and free.min() < 0.999             # 0.996 by 100 s (0.973 by 300 s)
