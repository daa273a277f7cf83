"""The kinematic sensor bank alone (pure): attitudes integrated exactly from body rates, IMU-grade
noise, faults injected on the sensed values; thresholds calibrated on a nominal realization."""

import functools
import math

import numpy as np
import pytest

from detector_service.kinematic_bank import (AXIS_GAIN, PATTERNS, UNISOLATED, KinematicBank, in_envelope,
                                             navigation_rates)
from ftc_bus import messages
from ftc_bus.messages import STATE_ORDER

pytestmark = pytest.mark.slow      # every test here flies for tens of seconds (scripts/test.sh prints the durations)

T_S, WINDOW, PERSIST = 0.03, 667, 67
NOISE = 5e-4          # rad, rad/s


def rates(t: float) -> np.ndarray:
    return np.array([0.05 * np.sin(0.7 * t) + 0.02 * np.sin(2.1 * t),
                     0.03 * np.sin(0.4 * t) + 0.02 * np.sin(1.3 * t),
                     0.02 + 0.03 * np.sin(0.5 * t)])


def velocity_body_ftps(t: float) -> np.ndarray:
    """Earth-relative body velocity (u, v, w) of a 90 kt transport with the probing sines."""
    return np.array([150.0 + 2.0 * np.sin(0.3 * t), 0.5 * np.sin(0.6 * t), 9.0 + 1.0 * np.sin(0.8 * t)])


def _derivative(x: tuple, w, v) -> tuple:
    """d/dt [φ, θ, ψ, N, E, D] = [E(φ, θ) ω, R(φ, θ, ψ) v_b] (ZYX), written out independently of the
    bank's own kinematics."""
    sf, cf, st, ct, sp, cp = (math.sin(x[0]), math.cos(x[0]), math.sin(x[1]), math.cos(x[1]),
                              math.sin(x[2]), math.cos(x[2]))
    p, q, r = w
    u, v_, w_ = v
    y1, z1 = cf * v_ - sf * w_, sf * v_ + cf * w_
    x2 = ct * u + st * z1
    return (p + (sf * q + cf * r) * st / ct, cf * q - sf * r, (sf * q + cf * r) / ct,
            cp * x2 - sp * y1, sp * x2 + cp * y1, -st * u + ct * z1)


@functools.lru_cache(maxsize=4)
def _truth(samples: int, rates) -> np.ndarray:
    """The true [attitude, NED position] at each of the first `samples` sampling instants: RK4 with
    10 steps a sample. Noise-free, so one integration serves every seed and fault."""
    x, h, out = (0.02, 0.05, math.pi - 0.05, 0.0, 0.0, 0.0), T_S / 10, []
    for k in range(samples):
        out.append(x)
        for j in range(10):
            s = k * T_S + j * h
            w0, wh, w1 = rates(s), rates(s + h / 2), rates(s + h)
            v0, vh, v1 = velocity_body_ftps(s), velocity_body_ftps(s + h / 2), velocity_body_ftps(s + h)
            k1 = _derivative(x, w0, v0)
            k2 = _derivative(tuple(a + h / 2 * b for a, b in zip(x, k1)), wh, vh)
            k3 = _derivative(tuple(a + h / 2 * b for a, b in zip(x, k2)), wh, vh)
            k4 = _derivative(tuple(a + h * b for a, b in zip(x, k3)), w1, v1)
            x = tuple(a + h / 6 * (b1 + 2 * b2 + 2 * b3 + b4) for a, b1, b2, b3, b4 in zip(x, k1, k2, k3, k4))
    return np.array(out)


def flight(seconds: float, seed: int, fault=None, at_s: float = 60.0, rates=rates, with_position: bool = False):
    """Sensed states (STATE_ORDER) at T_S; fault = (channel, "bias" | "gain", value) from at_s.
    Heading starts near π so that it wraps; rates(t): the true body rates. with_position: the
    velocities too (0.1 ft/s of noise, as the GTM campaigns), and (states, NED positions [ft])
    integrated with the attitude (d/dt p = R v_b) is returned."""
    samples = int(seconds / T_S)
    truth = _truth(max(samples, int(300.0 / T_S)), rates)[:samples]
    t = np.arange(samples) * T_S
    rng = np.random.default_rng(seed)
    noise = rng.standard_normal((samples, len(STATE_ORDER) + (3 if with_position else 0)))
    z = np.zeros((samples, len(STATE_ORDER)))
    if with_position:
        velocity = [STATE_ORDER.index(n) for n in ("u_b_ftps", "v_b_ftps", "w_b_ftps")]
        z[:, velocity] = np.array([velocity_body_ftps(s) for s in t]) + 0.1 * noise[:, :3]
        noise = noise[:, 3:]
    z[:, [STATE_ORDER.index(n) for n in ("p_radps", "q_radps", "r_radps")]] = np.array([rates(s) for s in t])
    z[:, [STATE_ORDER.index(n) for n in ("phi_rad", "theta_rad", "psi_rad")]] = truth[:, :3]
    z[:, STATE_ORDER.index("psi_rad")] = (truth[:, 2] + np.pi) % (2 * np.pi) - np.pi
    if fault:
        i, faulty = STATE_ORDER.index(fault[0]), t >= at_s
        z[faulty, i] = z[faulty, i] + fault[2] if fault[1] == "bias" else z[faulty, i] * fault[2]
    z += NOISE * noise
    return (z, truth[:, 3:]) if with_position else z


@pytest.fixture(scope="module")
def thresholds():
    bank = KinematicBank(T_S, WINDOW, None, PERSIST, 0.0)
    for z in flight(300.0, seed=1):
        bank.step(z)
    return 3.0 * bank.max_explained


def decisions(thresholds, zs, isolation_confidence=0.0):
    bank = KinematicBank(T_S, WINDOW, thresholds, PERSIST, isolation_confidence)
    return [(k * T_S, d) for k, d in enumerate(bank.step(z) for z in zs) if d.changed]


def test_nominal_flight_of_another_seed_raises_nothing_while_the_heading_wraps(thresholds):
    zs = flight(300.0, seed=2)
    psi = zs[:, STATE_ORDER.index("psi_rad")]
    assert np.any(np.abs(np.diff(psi)) > np.pi)          # it did wrap
    assert decisions(thresholds, zs) == []


@pytest.mark.parametrize("channel", ["p_radps", "q_radps", "r_radps"])
def test_a_rate_gyro_bias_is_isolated_and_estimated(thresholds, channel):
    found = decisions(thresholds, flight(120.0, seed=3, fault=(channel, "bias", 0.002)))
    assert found, "not detected"
    t, d = found[0]
    assert d.pattern == (channel, "bias") and 60.0 < t < 75.0
    final = decisions(thresholds, flight(120.0, seed=3, fault=(channel, "bias", 0.002)))[-1][1]
    assert final.pattern == (channel, "bias")


def test_a_gain_fault_is_isolated_to_its_ambiguity_pair_and_estimated(thresholds):
    """θ sensor gain 1.1 on the absolute reading: detected within 20 s, and isolated, once the window
    holds enough of the fault, as the θ gain or the q gyro's (they differ only by E's cross terms);
    as the θ gain, β̂ = k − 1 ≈ 0.1. The reading's jump at the onset, (k − 1) θ, sits in the window
    for 20 s and is first taken for a q-gyro bias: the alert is updated."""
    found = decisions(thresholds, flight(150.0, seed=4, fault=("theta_rad", "gain", 1.1)))
    assert found and 60.0 < found[0][0] < 80.0
    t, d = found[-1]
    assert d.pattern in {("theta_rad", "gain"), ("q_radps", "gain")} and t < 100.0
    if d.pattern == ("theta_rad", "gain"):
        assert d.estimate == pytest.approx(0.1, abs=0.05)


def test_an_ambiguous_fault_is_raised_unisolated_then_isolated_to_its_axis(thresholds):
    """The θ gain above, with an isolation confidence of 0.1: the plain bank names the θ gain, the
    q gain, the θ gain again, each by a margin of ≈ 5 % (near-level flight hardly tells them
    apart). Gated, the fault is raised at the same sample but UNISOLATED, with that pair as its
    candidates, then isolated to the pitch axis (θ or q gain) once the pair leads the third pattern
    by the pair confidence; no single sensor is ever named. A clear case (a q-gyro bias,
    confidence ≈ 0.99) is named at once."""
    zs = flight(150.0, seed=4, fault=("theta_rad", "gain", 1.1))
    plain, gated = decisions(thresholds, zs), decisions(thresholds, zs, isolation_confidence=0.1)
    assert {d.pattern for _t, d in plain} == {("q_radps", "gain"), ("theta_rad", "gain")} and len(plain) >= 2
    assert max(d.confidence for _t, d in plain) < 0.1
    (t0, first), (t1, axis) = gated[0], gated[-1]
    assert first.pattern == UNISOLATED and t0 == plain[0][0] and first.estimate == 0.0
    assert set(first.candidates) == {("q_radps", "gain"), ("theta_rad", "gain")}
    assert axis.pattern == ("theta_rad", AXIS_GAIN) and t0 < t1 < 80.0 and axis.confidence >= 0.5
    # β̂ = k − 1 of the θ gain, diluted in a window not yet all fault
    assert axis.estimate > 0.0 and len(gated) == 2
    clear = decisions(thresholds, flight(120.0, seed=3, fault=("q_radps", "bias", 0.002)), isolation_confidence=0.1)
    assert clear[0][1].pattern == ("q_radps", "bias") and clear[0][1].candidates == ()


def test_navigation_rates_are_the_body_to_ned_rotation_and_its_attitude_sensitivities():
    attitude, v = np.array([0.3, -0.2, 2.5]), np.array([150.0, 3.0, 9.0])
    velocity, sensitivity = navigation_rates(attitude, v)
    assert np.allclose(velocity, messages.body_to_ned(*attitude, v))
    for j in range(3):
        step = np.zeros(3)
        step[j] = 1e-6
        numeric = (messages.body_to_ned(*(attitude + step), v) - messages.body_to_ned(*(attitude - step), v)) / 2e-6
        assert np.allclose(sensitivity[j], attitude[j] * numeric, atol=1e-6)


@pytest.mark.parametrize("channel, gain", [("theta_rad", 1.1), ("q_radps", 1.3)])
def test_the_navigation_rows_name_the_sensor_of_an_axis_gain(thresholds, channel, gain):
    """With positions the pitch axis's gain pair is split: a θ gain moves the NED velocity computed
    from the attitude (R(θ) v_b), a q gain does not; no decision names the other sensor. The same
    flight without positions is isolated to the axis only (as the previous test), and a NaN
    position is a usable attitude sample without the navigation row."""
    zs, positions = flight(150.0, seed=4, fault=(channel, "gain", gain), with_position=True)
    positions[4000] = np.nan
    for with_position in (True, False):
        bank = KinematicBank(T_S, WINDOW, thresholds, PERSIST, 0.1)
        found = [d for z, p in zip(zs, positions)
                 if (d := bank.step(z, position_ned_ft=p if with_position else None)).changed]
        named = {d.pattern for d in found} - {UNISOLATED}
        if with_position:
            assert named == {(channel, "gain")} and found[-1].pattern == (channel, "gain"), found
            # β̂: k − 1 for the θ gain, 1 − 1/k for the gyro's, diluted by the window's healthy part
            expected = gain - 1.0 if channel == "theta_rad" else 1.0 - 1.0 / gain
            assert 0.0 < found[-1].estimate < 1.3 * expected
        else:
            assert named == {("theta_rad", AXIS_GAIN)}, found


def test_thresholds_must_fit_the_bank():
    for bad in ([1.0] * (len(PATTERNS) - 1), [0.0] * len(PATTERNS)):
        with pytest.raises(ValueError):
            KinematicBank(T_S, WINDOW, bad, PERSIST, 0.0)
    for bad in ({"isolation_confidence": -0.1}, {"isolation_confidence": 1.0}, {"pair_confidence": 0.0}):
        with pytest.raises(ValueError, match="isolation_confidence"):
            KinematicBank(T_S, WINDOW, None, PERSIST, **{'isolation_confidence': 0.0, **bad})


def test_a_vertical_attitude_is_skipped_and_counted_not_a_crash(thresholds):
    bank = KinematicBank(T_S, WINDOW, thresholds, PERSIST, 0.0)
    zs = flight(30.0, seed=5)
    zs[100:103, STATE_ORDER.index("theta_rad")] = np.pi / 2          # E(φ, θ) singular there
    decisions_seen = [bank.step(z) for z in zs]
    assert bank.rejected >= 1 and not any(d.changed for d in decisions_seen)
    assert np.all(np.isfinite(bank.max_explained))


def test_a_departure_is_outside_the_envelope_and_raises_no_sensor_fault(thresholds):
    """A tumbling aircraft (GTM case 2), healthy sensors: the rates and attitudes are consistent,
    but the trapezoid rule's error at these angular accelerations is far above a fault's residual;
    without the envelope the bank named one gain after another."""
    def tumbling(t):
        tumble = 1.0 if 30.0 <= t < 45.0 else 0.0
        return rates(t) + tumble * np.array([2.5 * np.sin(6.0 * t), 1.5 * np.sin(4.6 * t), 1.0 * np.sin(5.3 * t)])

    bank = KinematicBank(T_S, WINDOW, thresholds, PERSIST, 0.0)
    seen = [bank.step(z) for z in flight(70.0, seed=6, rates=tumbling)]
    assert not any(d.changed for d in seen)
    assert bank.rejected >= 0.8 * 15.0 / T_S


def test_the_envelope_keeps_a_damaged_aircrafts_ringing_and_skips_onsets():
    """Measured on the 100 kt flap-loss flight (T = 0.03 s): its roll ringing changes p by up to
    0.046 rad/s in a sample (1.5 rad/s²) on kinematics consistent to 5e-5 rad, and must be kept (a
    skipped sample breaks the telescoping of the attitude noise); the start-up and damage-onset
    samples (0.09 to 0.28 rad/s in a sample) leave 1e-3 rad of trapezoid error and are skipped."""
    attitude, rates = np.radians([2.0, 1.0, 85.0]), np.array([-0.16, 0.016, 0.006])
    assert in_envelope(attitude, rates, np.array([0.046, 0.005, 0.003]), 0.03)
    assert not in_envelope(attitude, rates, np.array([-0.09, 0.001, -0.001]), 0.03)
    assert not in_envelope(attitude, rates, np.array([-0.163, 0.026, -0.007]), 0.03)


@pytest.mark.parametrize("every_s", [3.0, 0.3])
def test_a_lost_sample_is_bridged_by_a_residual_over_the_gap(thresholds, every_s):
    """One sample in 3 s, or in 0.3 s, never arrives (healthy sensors). Told how many were lost, the
    bank's next residual spans the gap and nothing is declared: the largest statistic stays that of
    an unbroken run (< 0.7 here); integrated over one period as if nothing were lost, the gap reads
    as a fault (each lost sample leaves ≈ T ω of residual). Weighted by the gap's span rather than
    one period's, the statistic reached 1.7 (one in 3 s) and 13 (one in 0.3 s)."""
    def fly(tell: bool, seed: int) -> tuple[list, float]:
        bank, seen, lost = KinematicBank(T_S, WINDOW, thresholds, PERSIST, 0.0), [], 0
        for k, z in enumerate(flight(100.0, seed=seed)):
            if k >= 30.0 / T_S and k % int(every_s / T_S) == 0:
                lost += 1
                continue
            seen.append(bank.step(z, lost if tell else 0))
            lost = 0
        return [d for d in seen if d.changed], max(d.statistic for d in seen)
    for seed in (6, 7):
        changes, largest = fly(True, seed)
        assert changes == [] and largest < 0.7
        assert fly(False, seed)[0] != []


def test_an_unusable_reading_is_skipped_and_counted_and_bridged(thresholds):
    """A q reading not finite once every 3 s: each is counted, and the residual after it spans it."""
    zs = flight(100.0, seed=6)
    bad = np.arange(int(30.0 / T_S), len(zs), int(3.0 / T_S))
    zs[bad, STATE_ORDER.index("q_radps")] = np.nan
    bank = KinematicBank(T_S, WINDOW, thresholds, PERSIST, 0.0)
    seen = [bank.step(z) for z in zs]
    assert bank.rejected == len(bad)
    assert not any(d.changed for d in seen) and np.all(np.isfinite(bank.max_explained))
