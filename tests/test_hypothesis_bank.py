"""The damage front (detector_service/hypothesis_bank.py): a linear system flown by its healthy
model, then by one of two damaged ones."""

import dataclasses

import numpy as np
import pytest

from detector_service import hypothesis_bank as hb
from ftc_aircraft.air_data import WIND_INPUTS
from ftc_stack.calibration import autoregression

STATES = ("u_b_ftps", "w_b_ftps", "q_radps", "theta_rad", "v_b_ftps", "r_radps", "p_radps", "phi_rad", "psi_rad")
RNG = np.random.default_rng(0)
A0 = np.eye(9) * 0.9 + 0.02 * RNG.standard_normal((9, 9))
B0 = 0.1 * RNG.standard_normal((9, 2))
HEALTHY = hb.Hypothesis(0, "healthy", A0, B0, np.zeros(9))
# one loses the second input's effect, the other gains a moment offset on q
DAMAGED = [hb.Hypothesis(1, "input lost", A0, B0 * [1.0, 0.0], np.zeros(9), ("rudder_deg",)),
           hb.Hypothesis(2, "offset", A0, B0, np.eye(9)[2] * -0.05)]
MODELS = [HEALTHY, *DAMAGED]
NOISE = 0.01
PERIOD_S = 0.03
SETTINGS = hb.FrontSettings(thresholds=(1.0, 1.0), sigma=(NOISE,) * 6, drift=1.0, isolation_s=0.3, settle_s=3.0)


def fly(n: int, seed: int, switch_to: hb.Hypothesis | None = None, at: int = 0, noise: float = NOISE,
        colour: float = 0.0):
    """(dx(k), du(k) held after it) for k = 0 … n−1; colour: the process noise is AR(1) with that
    coefficient (its spread still `noise`), as turbulence is."""
    rng = np.random.default_rng(seed)
    x, w, dx, du = np.zeros(9), np.zeros(9), [], []
    for k in range(n):
        u = np.array([np.sin(0.07 * k), np.sin(0.13 * k + 1.0)])       # a rich input, measured
        dx.append(x)
        du.append(u)
        m = switch_to if switch_to is not None and k >= at else HEALTHY
        w = colour * w + np.sqrt(1 - colour ** 2) * noise * rng.standard_normal(9)
        x = m.A @ x + m.B @ u + m.f + w
    return np.array(dx), np.array(du)


def run(front: hb.DamageFront, dx, du) -> list[hb.FrontDecision]:
    return [front.step(*pair) for pair in zip(dx, du)]


def largest_statistic(seed: int, settings=SETTINGS, noise: float = NOISE) -> np.ndarray:
    unbounded = dataclasses.replace(settings, thresholds=(float("inf"),) * 2)
    front = hb.DamageFront(MODELS, unbounded, PERIOD_S, STATES)
    return np.max([front.step(*pair) and front.statistic for pair in zip(*fly(3000, seed, noise=noise))], axis=0)


def test_the_healthy_innovations_are_the_noise_and_a_true_damage_model_wins_its_likelihood():
    front = hb.DamageFront(MODELS, dataclasses.replace(SETTINGS, thresholds=(1e9, 1e9)), PERIOD_S, STATES)
    dx, du = fly(2000, seed=1, switch_to=DAMAGED[1], at=0)
    innovations, llr = [], []
    for k in range(1, len(dx)):
        r = front.innovations(dx[k - 1], du[k - 1], dx[k])
        innovations.append(r[0])
        llr.append(front.log_likelihood_ratios(r))
    # the flown model is "offset": the healthy innovation carries its −0.05 on q̇, the ratio favours it
    assert np.mean(innovations, axis=0)[2] == pytest.approx(-0.05, abs=0.002)
    assert np.mean(llr, axis=0)[1] > 5.0 > np.mean(llr, axis=0)[0]


def test_pages_recursion_with_its_onset_and_no_test_while_settling():
    front = hb.DamageFront(MODELS, dataclasses.replace(SETTINGS, thresholds=(1e9, 1e9), settle_s=0.0),
                           PERIOD_S, STATES)
    sequence = [np.array([1.0, 0.0]), np.array([-5.0, 0.0]), np.array([2.0, 0.0]), np.array([2.0, 3.0])]
    expected = [[0.0, 0.0], [0.0, 0.0], [1.0, 0.0], [2.0, 2.0]]
    front.step(np.zeros(9), np.zeros(2))
    for llr, want in zip(sequence, expected):
        front.log_likelihood_ratios = lambda _r, value=llr: value
        front.step(np.zeros(9), np.zeros(2))
        np.testing.assert_allclose(front.statistic, want)
    assert front._left_zero.tolist() == [3, 4]      # the sample after S_c last left zero


@pytest.mark.parametrize("isolation", ["likelihood", "scaled"])
def test_a_switch_to_a_damaged_model_is_seen_at_once_and_named_while_healthy_flight_stays_quiet(isolation):
    thresholds = tuple(2 * np.maximum(largest_statistic(seed=2), 1.0))
    settings = dataclasses.replace(SETTINGS, thresholds=thresholds, isolation=isolation)
    quiet = run(hb.DamageFront(MODELS, settings, PERIOD_S, STATES), *fly(3000, seed=3))
    assert not any(d.alarmed for d in quiet)
    for index, truth in enumerate(DAMAGED):
        decisions = run(hb.DamageFront(MODELS, settings, PERIOD_S, STATES), *fly(1500, seed=5 + index, switch_to=truth,
                                                                                 at=1000))
        alarm = next(k for k, d in enumerate(decisions) if d.alarm_raised)
        declared = next(k for k, d in enumerate(decisions) if d.changed)
        assert 1000 <= alarm < 1030, alarm
        assert declared == alarm + 9                 # the isolation window: 0.3 s of 0.03 s samples
        assert decisions[declared].declared is truth
        assert 990 <= decisions[declared].onset_sample <= alarm + 1
        assert all(d.declared is truth and not d.changed for d in decisions[declared + 1:])   # latched


def test_the_running_spread_keeps_rough_air_quiet_and_retarget_inhibits_the_test():
    """Calibrated in calm and in rough air (as `ftc calibrate --turbulence` does), the front with its
    running σ stays quiet in rough air on another seed; with σ fixed at the calm value it alarms."""
    running = dataclasses.replace(SETTINGS, sigma_tau_s=3.0, settle_s=20.0)
    largest = np.maximum(largest_statistic(2, running), largest_statistic(2, running, noise=3 * NOISE))
    thresholds = tuple(2 * np.maximum(largest, 1.0))
    rough = fly(6000, seed=8, noise=3 * NOISE)
    fixed = dataclasses.replace(running, thresholds=thresholds, sigma_tau_s=1e9)
    assert any(d.alarmed for d in run(hb.DamageFront(MODELS, fixed, PERIOD_S, STATES), *rough))
    running = dataclasses.replace(running, thresholds=thresholds)
    assert not any(d.alarmed for d in run(hb.DamageFront(MODELS, running, PERIOD_S, STATES), *rough))
    front = hb.DamageFront(MODELS, dataclasses.replace(SETTINGS, thresholds=thresholds), PERIOD_S, STATES)
    dx, du = fly(1500, seed=6, switch_to=DAMAGED[1], at=1000)
    run(front, dx[:900], du[:900])
    front.retarget(MODELS, inhibit_samples=150)          # the damage at 1000 comes while it is inhibited
    decisions = run(front, dx[900:], du[900:])
    assert 150 <= next(k for k, d in enumerate(decisions) if d.alarm_raised) <= 155


def test_a_scheduled_change_takes_the_calibration_at_its_speed():
    """The speed schedule interpolates σ and h_c linearly; a retarget with them replaces both (the
    running σ restarts there), a retarget without keeps the old ones."""
    schedule = (hb.FrontPoint(100.0, (2.0,) * 6, (20.0, 40.0)), hb.FrontPoint(90.0, (1.0,) * 6, (10.0, 20.0)))
    settings = dataclasses.replace(SETTINGS, thresholds=(10.0, 20.0), schedule=schedule)
    assert settings.at_speed(97.5) == hb.FrontPoint(97.5, (1.75,) * 6, (17.5, 35.0))
    with pytest.raises(ValueError, match="outside the calibrated speeds"):
        settings.at_speed(101.0)
    front = hb.DamageFront(MODELS, settings, PERIOD_S, STATES)
    front.retarget(MODELS, 10)
    assert list(front.thresholds) == [10.0, 20.0] and np.allclose(front.variance, NOISE ** 2)
    front.retarget(MODELS, 10, settings.at_speed(100.0))
    assert list(front.thresholds) == [20.0, 40.0] and np.allclose(front.variance, 4.0)


def test_scaled_isolation_names_a_damage_of_half_the_modelled_size_by_its_direction():
    """Hypotheses: an offset on q̇ (−0.05), and a smaller one on q̇ and ẇ (−0.02 each). The flown
    damage is half the first: Σ ℓ_c prefers the second (its size fits better, its direction not),
    the scaled GLR the first (its direction is exact)."""
    on_q = hb.Hypothesis(1, "q offset", A0, B0, np.eye(9)[2] * -0.05)
    on_q_and_w = hb.Hypothesis(2, "q and w offsets", A0, B0, (np.eye(9)[2] + np.eye(9)[1]) * -0.02)
    flown = hb.Hypothesis(1, "half the q offset", A0, B0, np.eye(9)[2] * -0.025)
    models = [HEALTHY, on_q, on_q_and_w]
    named = {}
    for isolation in ("likelihood", "scaled"):
        settings = dataclasses.replace(SETTINGS, thresholds=(50.0, 50.0), drift=0.2, sigma_tau_s=1e9,
                                       isolation=isolation, isolation_s=1.5)
        front = hb.DamageFront(models, settings, PERIOD_S, STATES)
        decisions = run(front, *fly(1500, seed=11, switch_to=flown, at=1000))
        assert 1000 <= next(k for k, d in enumerate(decisions) if d.alarm_raised) < 1150
        named[isolation] = next(d for d in decisions if d.changed).declared
    assert named == {"likelihood": on_q_and_w, "scaled": on_q}


def test_settings_that_do_not_fit_the_models_are_refused():
    with pytest.raises(ValueError, match="thresholds needs 2 positive values"):
        hb.DamageFront(MODELS, dataclasses.replace(SETTINGS, thresholds=(1.0,)), PERIOD_S, STATES)
    with pytest.raises(ValueError, match="sigma needs 6 positive values"):
        hb.DamageFront(MODELS, dataclasses.replace(SETTINGS, sigma=(0.0,) * 6), PERIOD_S, STATES)
    with pytest.raises(ValueError, match="whitening needs, per lag, 6 values"):
        hb.DamageFront(MODELS, dataclasses.replace(SETTINGS, whitening=((0.9,) * 5,)), PERIOD_S, STATES)


def test_the_autoregression_of_coloured_noise_is_recovered():
    rng = np.random.default_rng(4)
    flights = []
    for _ in range(2):
        r = np.zeros((20000, 2))
        for k in range(2, len(r)):
            r[k] = [0.6, -0.3] * r[k - 1] + [0.3, 0.0] * r[k - 2] + rng.standard_normal(2)
        flights.append(r)
    phi = np.array(autoregression(flights, 2))
    assert np.allclose(phi, [[0.6, -0.3], [0.3, 0.0]], atol=0.02)
    assert autoregression(flights, 0) == ()


def calibrated(colour: float, order: int, seeds=(2, 3)) -> hb.FrontSettings:
    """SETTINGS calibrated on nominal flights in coloured noise as ftc calibrate does: φ of the
    centred healthy innovations, σ of the whitened ones, h_c = 2 × the largest S_c."""
    def record(settings, attribute):
        out = []
        for seed in seeds:
            front = hb.DamageFront(MODELS, settings, PERIOD_S, STATES)
            for pair in zip(*fly(3000, seed, colour=colour)):
                front.step(*pair)
                if front.tested:
                    out.append(getattr(front, attribute).copy())
        return np.array(out)
    settings = dataclasses.replace(SETTINGS, thresholds=(float("inf"),) * 2, sigma=(1.0,) * 6, sigma_tau_s=1e9)
    whitening = autoregression([record(settings, "centred")], order)
    settings = dataclasses.replace(settings, whitening=whitening)
    settings = dataclasses.replace(settings, sigma=tuple(np.sqrt(np.mean(record(settings, "innovation") ** 2, axis=0))))
    largest = record(settings, "statistic").max(axis=0)
    return dataclasses.replace(settings, thresholds=tuple(2 * np.maximum(largest, 1.0)))


def test_whitened_innovations_see_an_offset_in_coloured_noise_at_once():
    """Process noise as turbulence makes it (AR(1), 0.97 from one sample to the next): a step
    offset of 1.5 σ on q̇ is found within a few samples of its onset through the whitened
    innovations, and not for long without them; neither alarms on a nominal flight of another seed."""
    flown = hb.Hypothesis(2, "offset", A0, B0, np.eye(9)[2] * -1.5 * NOISE)
    models = [HEALTHY, DAMAGED[0], flown]
    delays = {}
    for order in (0, 2):
        settings = calibrated(0.97, order)
        nominal = run(hb.DamageFront(models, settings, PERIOD_S, STATES), *fly(3000, seed=9, colour=0.97))
        assert not any(d.alarmed for d in nominal)
        decisions = run(hb.DamageFront(models, settings, PERIOD_S, STATES),
                        *fly(3000, seed=10, switch_to=flown, at=1000, colour=0.97))
        alarm = next((k for k, d in enumerate(decisions) if d.alarm_raised), None)
        delays[order] = None if alarm is None else alarm - 1000
    assert delays[2] is not None and 0 <= delays[2] <= 5, delays
    assert delays[0] is None or delays[0] > 10 * max(delays[2], 1), delays


# --- air data: the gust as a measured disturbance ------------------------------------------------
GUST_INPUT = 0.05 * np.random.default_rng(7).standard_normal((9, 3))      # G = ∂x(k+1)/∂w


def measuring_wind(m: hb.Hypothesis) -> hb.Hypothesis:
    return dataclasses.replace(m, B=np.hstack([m.B, GUST_INPUT]), columns=("a", "b", *WIND_INPUTS))


def fly_gusty(n: int, seed: int, switch_to: hb.Hypothesis | None = None, at: int = 0):
    """(dx, du, measured wind) as fly(), with a slow gust w (AR(1), 0.98, spread 1 ft/s) through
    GUST_INPUT that the air data measure to 0.02 ft/s."""
    rng = np.random.default_rng(seed)
    x, w, out = np.zeros(9), np.zeros(3), []
    for k in range(n):
        u = np.array([np.sin(0.07 * k), np.sin(0.13 * k + 1.0)])
        w = 0.98 * w + np.sqrt(1 - 0.98 ** 2) * rng.standard_normal(3)
        out.append((x, u, w + 0.02 * rng.standard_normal(3)))
        m = switch_to if switch_to is not None and k >= at else HEALTHY
        x = m.A @ x + m.B @ u + GUST_INPUT @ w + m.f + NOISE * rng.standard_normal(9)
    return out


def test_the_air_datas_wind_takes_the_gust_out_of_the_innovations_and_a_damage_shows_at_once():
    """A gust 5 × the process noise on the moments: with its measured columns G the healthy
    innovations are the process noise again (and the front needs the wind); without them they
    are several times larger, and an offset of 3 σ that the air-data front names within ten
    samples is missed or found much later at thresholds calibrated alike (2 × the largest S_c
    of two nominal gusty flights)."""
    flown = hb.Hypothesis(2, "offset", A0, B0, np.eye(9)[2] * -3 * NOISE)
    variants = {"air data": [measuring_wind(m) for m in (HEALTHY, DAMAGED[0], flown)],
                "no air data": [HEALTHY, DAMAGED[0], flown]}
    delays, spread = {}, {}
    for name, models in variants.items():
        def steps(flight, air=name == "air data"):
            return [s if air else s[:2] for s in flight]
        unbounded = dataclasses.replace(SETTINGS, thresholds=(float("inf"),) * 2)
        largest, centred = np.zeros(2), []
        for seed in (2, 3):
            front = hb.DamageFront(models, unbounded, PERIOD_S, STATES)
            for s in steps(fly_gusty(3000, seed)):
                front.step(*s)
                largest = np.maximum(largest, front.statistic)
                centred.append(front.centred.copy())
        spread[name] = np.sqrt(np.mean(np.array(centred)[100:] ** 2, axis=0))
        settings = dataclasses.replace(SETTINGS, thresholds=tuple(2 * np.maximum(largest, 1.0)))
        front = hb.DamageFront(models, settings, PERIOD_S, STATES)
        decisions = [front.step(*s) for s in steps(fly_gusty(3000, 10, switch_to=flown, at=1500))]
        alarm = next((k for k, d in enumerate(decisions) if d.alarm_raised), None)
        delays[name] = None if alarm is None else alarm - 1500
        if name == "air data":
            assert front.declared is not None and front.declared.case == 2
    assert np.all(spread["air data"][[2, 4, 5]] < 1.5 * NOISE), spread
    assert np.all(spread["no air data"][[2, 4, 5]] > 3 * NOISE), spread
    assert delays["air data"] is not None and 0 <= delays["air data"] <= 10, delays
    assert delays["no air data"] is None or delays["no air data"] > 10 * max(delays["air data"], 1), delays
    with pytest.raises(ValueError, match="needs the air data's wind"):
        hb.DamageFront(variants["air data"], SETTINGS, PERIOD_S, STATES).step(np.zeros(9), np.zeros(2))
