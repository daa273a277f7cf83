"""The damage-hypothesis bank on one-step innovations (detector_service/hypothesis_bank.py): a
linear system flown by its healthy model, then by one of two damaged ones."""

import numpy as np

from detector_service import hypothesis_bank as hb

ROWS = [0, 1, 2]
A0 = np.array([[0.95, 0.05, 0.0], [0.0, 0.9, 0.1], [0.02, 0.0, 0.85]])
B0 = np.array([[0.1, 0.0], [0.0, 0.2], [0.05, 0.05]])
HEALTHY = hb.Hypothesis("healthy", A0, B0, np.zeros(3))
# one loses the second input's effect, the other gains a moment offset
DAMAGED = [hb.Hypothesis("input lost", A0, B0 * [1.0, 0.0], np.zeros(3)),
           hb.Hypothesis("offset", A0, B0, np.array([0.0, 0.0, -0.05]))]
NOISE = 0.01


def fly(model: hb.Hypothesis, n: int, seed: int, switch_to: hb.Hypothesis | None = None, at: int = 0):
    rng = np.random.default_rng(seed)
    x, dx, du = np.zeros(3), [np.zeros(3)], [np.zeros(2)]
    for k in range(n - 1):
        u = np.array([np.sin(0.07 * k), np.sin(0.13 * k + 1.0)])       # a rich input, measured
        m = switch_to if switch_to is not None and k >= at else model
        x = m.A @ x + m.B @ u + m.f + NOISE * rng.standard_normal(3)
        dx.append(x)
        du.append(u)
    return np.array(dx), np.array(du)


def test_innovations_of_the_true_model_are_its_noise():
    dx, du = fly(HEALTHY, 2000, seed=1)
    r = hb.innovations(HEALTHY, dx, du, ROWS)
    assert r.shape == (1999, 3)
    np.testing.assert_allclose(r.std(axis=0), NOISE, rtol=0.1)
    assert np.abs(hb.innovations(DAMAGED[1], dx, du, ROWS).mean(axis=0)[2] - 0.05) < 0.002


def test_cusum_is_pages_recursion():
    llr = np.array([[1.0, -5.0, 2.0, 2.0], [0.0, 0.0, 0.0, 3.0]])
    np.testing.assert_allclose(hb.cusum(llr, drift=0.5), [[0.5, 0.0, 1.5, 3.0], [0.0, 0.0, 0.0, 2.5]])


def test_a_switch_to_a_damaged_model_is_seen_at_once_and_named_while_healthy_flight_stays_quiet():
    sigma = hb.innovations(HEALTHY, *fly(HEALTHY, 3000, seed=2), ROWS).std(axis=0)
    calibration = hb.log_likelihood_ratios(HEALTHY, DAMAGED, *fly(HEALTHY, 3000, seed=3), sigma, ROWS)
    thresholds = 2 * hb.cusum(calibration, drift=1.0).max(axis=1)
    quiet = hb.log_likelihood_ratios(HEALTHY, DAMAGED, *fly(HEALTHY, 3000, seed=4), sigma, ROWS)
    assert hb.first_alarm(hb.cusum(quiet, drift=1.0), thresholds) is None
    for index, truth in enumerate(DAMAGED):
        dx, du = fly(HEALTHY, 1500, seed=5 + index, switch_to=truth, at=1000)
        llr = hb.log_likelihood_ratios(HEALTHY, DAMAGED, dx, du, sigma, ROWS)
        alarm = hb.first_alarm(hb.cusum(llr, drift=1.0), thresholds, start=0)
        assert alarm is not None and 1000 <= alarm < 1030, alarm
        assert hb.isolate(llr, alarm, window=50) == index


def test_the_running_spread_follows_the_noise_level_from_the_calibrated_start():
    rng = np.random.default_rng(9)
    r = np.concatenate([0.01 * rng.standard_normal((2000, 3)), 0.03 * rng.standard_normal((4000, 3))])
    sigma = hb.running_spread(r, np.full(3, 0.01), time_constant_samples=300)
    np.testing.assert_allclose(sigma[0], 0.01)
    np.testing.assert_allclose(sigma[1900], 0.01, rtol=0.25)
    np.testing.assert_allclose(sigma[-1], 0.03, rtol=0.25)
