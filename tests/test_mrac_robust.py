"""Interactor degree 2 (a whole-sample loop delay in the design model) and the robust
modifications of the adaptive laws (dead zone, switching σ, projection), on the linearized GTM."""

import numpy as np
import pytest

from fcc_service import design, mrac_kernel
from ftc_aircraft import conditions
from fcc_service.mrac import DiscreteMRAC, MracConfig
from plant_service import linear_gtm as lg

T = 0.02
NOMINAL = lg.discrete(lg.HEALTHY, T)
DAMAGED = lg.discrete(lg.WING_TIP_DAMAGE, T)
C = lg.OUTPUT_MATRIX


def reference(t):
    return np.array([4 * np.pi / 180 * np.sin(0.1 * t), -8 * np.pi / 180 * np.sin(0.15 * t)])


def fly_delayed(config: MracConfig, delay_in_design: bool, duration_s=60.0, damage_at_s=20.0, noise_std=0.0,
                seed=0, on_step=None):
    """The sampled linear GTM with a one-sample command delay, x(k+1) = A x(k) + B Δu(k−1) (+ f0 after
    the damage); the design model has the delay (ρ = 2) or not (ρ = 1)."""
    A, B = NOMINAL.A, NOMINAL.B
    if delay_in_design:
        Ad, Bd, Cd = design.with_input_delay(A, B, C, 1)
    else:
        Ad, Bd, Cd = A, B, C
    ctl = DiscreteMRAC(Ad, Bd, Cd, [-1, 1], config)
    rng = np.random.default_rng(seed)
    x, u_prev = np.zeros(9), np.zeros(2)
    errors, commands = [], []
    for k in range(int(round(duration_s / T))):
        t = k * T
        plant = DAMAGED if t >= damage_at_s else NOMINAL
        measured = x + noise_std * rng.standard_normal(9)
        state = np.concatenate([measured, u_prev]) if delay_in_design else measured
        step = ctl.step(state, reference(t))
        if on_step:
            on_step(ctl, step)
        errors.append(step.e)
        commands.append(step.du)
        f0 = plant.f0 if t >= damage_at_s else 0.0
        x = plant.A @ x + plant.B @ u_prev + f0
        u_prev = step.du
        if not np.all(np.isfinite(x)) or np.abs(x).max() > 1e6:
            break
    return np.array(errors), np.array(commands), ctl


def rms(e):
    return np.sqrt(np.mean(e ** 2, axis=0))


def test_with_input_delay_raises_the_relative_degree_and_keeps_kp():
    Ad, Bd, Cd = design.with_input_delay(NOMINAL.A, NOMINAL.B, C, 1)
    assert conditions.relative_degrees(Ad, Bd, Cd) == [2, 2]
    assert np.allclose(conditions.high_frequency_gain(Ad, Bd, Cd, 2), C @ NOMINAL.B)
    with pytest.raises(design.DesignError, match=r"\(A3\).*relative degrees \[2, 2\]"):
        DiscreteMRAC(Ad, Bd, Cd, [-1, 1], MracConfig(interactor_degree=1))


def test_degree_two_interactor_tracks_through_a_one_sample_delay_and_damage():
    errors, _, _ = fly_delayed(MracConfig(interactor_degree=2, gamma_fraction=0.3), delay_in_design=True)
    assert len(errors) == int(60 / T)
    assert np.all(rms(errors[-int(20 / T):]) < 0.01 * np.radians([4, 8]))


def test_degree_one_design_departs_on_the_delayed_plant():
    """The same plant, the delay left out of the design: the §7.3 controller as printed diverges."""
    errors, _, _ = fly_delayed(MracConfig(gamma_fraction=0.3), delay_in_design=False, duration_s=20.0)
    assert len(errors) < int(20 / T) or np.abs(errors[-1]).max() > 1.0


def test_dead_zone_stops_noise_driven_drift():
    """Healthy plant, sensor noise only (Θ(0) = Θ*): the plain laws move Θ on noise; a dead zone
    above the noise's ‖ε‖/m (at most 4.7e-3 here, at start-up) holds it exactly. Found on the
    way: a dead zone *inside* the noise band (1e-4) lets one start-up update through and then
    freezes a destabilised Θ, because ‖ε‖/m stays small while the signals, and m, grow together;
    so the dead zone must cover the whole noise band, start-up included."""
    noisy = dict(duration_s=30.0, damage_at_s=1e9, noise_std=2e-3)
    base = dict(interactor_degree=2, gamma_fraction=0.3, init_fraction=1.0)
    _, _, plain = fly_delayed(MracConfig(**base), True, **noisy)
    errors, _, held = fly_delayed(MracConfig(**base, dead_zone=5e-3), True, **noisy)
    assert np.linalg.norm(plain.Theta - plain.initial[0]) > 0.5
    assert np.array_equal(held.Theta, held.initial[0]) and held.updates_skipped == held.k == len(errors)
    assert np.abs(errors).max() < 0.02                          # and the loop flies on its design gains


def test_dead_zone_still_adapts_to_damage():
    """No noise: the damage's ‖ε‖/m right after the onset is above a small dead zone, so the
    controller still adapts and tracks (a dead zone that also hid the damage would freeze Θ)."""
    errors, _, ctl = fly_delayed(MracConfig(interactor_degree=2, gamma_fraction=0.3, dead_zone=1e-7), True)
    assert ctl.updates_skipped < ctl.k
    assert np.all(rms(errors[-int(20 / T):]) < 0.01 * np.radians([4, 8]))


def test_switching_sigma_bounds_noise_driven_drift():
    """Sensor noise, 60 s: the plain laws let Θ wander; switching σ (M0 = 0.1, leakage 1 % of Θ's
    deviation per sample at 2 M0) holds it near M0."""
    noisy = dict(duration_s=60.0, damage_at_s=1e9, noise_std=2e-3)
    base = dict(interactor_degree=2, gamma_fraction=0.3, init_fraction=1.0)
    ctl = fly_delayed(MracConfig(**base), True, **noisy)[2]
    sigma0 = 0.01 / np.abs(np.diag(ctl.Ds)).max()         # σ0·γi ≤ 0.01: the leak per sample
    _, leaky = fly_delayed(MracConfig(**base, sigma0=sigma0, sigma_m0=0.1), True, **noisy)[1:]
    plain_total = np.linalg.norm(ctl.Theta - ctl.initial[0])
    leaky_total = np.linalg.norm(leaky.Theta - leaky.initial[0])
    assert plain_total > 0.5                      # the noise does move the plain laws' Θ
    assert leaky_total < 0.5 * plain_total
    assert np.all(mrac_kernel._channel_sigma(leaky.Theta - leaky.initial[0], True, sigma0, leaky.sigma_m0) <= sigma0)


def test_switching_sigma_is_per_channel():
    """M0 per channel: a small M0 on channel 1 holds its column of Θ, an M0 far above the drift on
    channel 2 leaves its column exactly where the plain laws take it while channel 1 stays put
    (the leak of one channel does not touch another's parameters)."""
    noisy = dict(duration_s=30.0, damage_at_s=1e9, noise_std=2e-3)
    base = dict(interactor_degree=2, gamma_fraction=0.3, init_fraction=1.0)
    plain = fly_delayed(MracConfig(**base), True, **noisy)[2]
    sigma0 = 0.01 / np.abs(np.diag(plain.Ds)).max()
    mixed = fly_delayed(MracConfig(**base, sigma0=sigma0, sigma_m0=(0.05, 1e6)), True, **noisy)[2]
    drift = lambda ctl: np.linalg.norm(ctl.Theta - ctl.initial[0], axis=0)  # noqa: E731
    assert drift(plain)[0] > 0.2
    assert drift(mixed)[0] < 0.5 * drift(plain)[0]
    assert drift(mixed)[1] > 0.5 * drift(plain)[1] > 0
    with pytest.raises(design.DesignError, match="sigma_m0 must be one number or 2"):
        DiscreteMRAC(*design.with_input_delay(NOMINAL.A, NOMINAL.B, C, 1), [-1, 1],
                     MracConfig(**base, sigma0=1e-3, sigma_m0=(1.0, 1.0, 1.0)))


def test_projection_keeps_theta_inside_its_ball():
    seen = {"max": 0.0}

    def watch(ctl, _step):
        seen["max"] = max(seen["max"], np.linalg.norm(ctl.Theta - ctl.initial[0]))

    free = fly_delayed(MracConfig(interactor_degree=2, gamma_fraction=0.3, init_fraction=0.8), True)
    free_offset = np.linalg.norm(free[2].Theta - free[2].initial[0])
    radius = 0.5 * free_offset                    # binding: the free laws go twice as far
    errors, _, ctl = fly_delayed(MracConfig(interactor_degree=2, gamma_fraction=0.3, init_fraction=0.8,
                                            projection_radius=radius), True, on_step=watch)
    assert seen["max"] <= radius * (1 + 1e-9)
    assert len(errors) == len(free[0]) and np.all(np.isfinite(errors))     # still flies, bounded


def test_held_rows_stay_at_their_design_values():
    Ad, Bd, Cd = design.with_input_delay(NOMINAL.A, NOMINAL.B, C, 1)
    held = (9, 10)
    ctl = DiscreteMRAC(Ad, Bd, Cd, [-1, 1], MracConfig(interactor_degree=2, gamma_fraction=0.3), held_rows=held)
    rng = np.random.default_rng(1)
    for k in range(200):
        ctl.step(rng.standard_normal(11) * 1e-2, reference(k * T))
    assert np.array_equal(ctl.Theta[list(held)], ctl.initial[0][list(held)])
    assert not np.allclose(ctl.Theta[:9], ctl.initial[0][:9])


def test_row_weights_scale_each_row_of_the_update_and_only_that_row():
    """Γζ of (7.3.23): on the same signals, row j of Θ moves by wj times what it moves unweighted
    (weight 1 is the text's law, bit for bit), leak included (switching σ on, past M0)."""
    Ad, Bd, Cd = design.with_input_delay(NOMINAL.A, NOMINAL.B, C, 1)
    config = MracConfig(interactor_degree=2, gamma_fraction=0.3, sigma0=0.1, sigma_m0=1e-3)
    weights = np.ones(11 + 2 + 1)
    weights[[0, 1]] = 0.1
    plain = DiscreteMRAC(Ad, Bd, Cd, [-1, 1], config)
    ones = DiscreteMRAC(Ad, Bd, Cd, [-1, 1], config, row_weights=np.ones(14))
    weighted = DiscreteMRAC(Ad, Bd, Cd, [-1, 1], config, row_weights=weights)
    rng = np.random.default_rng(3)
    for k in range(50):
        # each step starts from the plain law's parameters, so both see the same signals
        before_plain = plain.Theta.copy()
        weighted.Theta = before_plain.copy()
        dx, r = rng.standard_normal(11) * 1e-2, reference(k * T)
        for ctl in (plain, ones, weighted):
            ctl.step(dx, r)
        assert np.array_equal(ones.Theta, plain.Theta)
        moved, moved_weighted = plain.Theta - before_plain, weighted.Theta - before_plain
        assert np.allclose(moved_weighted, weights[:, None] * moved, rtol=1e-12, atol=1e-15)
    assert np.abs(moved[:2]).max() > 0


def test_bad_robust_options_are_refused():
    Ad, Bd, Cd = design.with_input_delay(NOMINAL.A, NOMINAL.B, C, 1)
    for bad in (np.zeros(14), np.full(14, 1.5), np.ones(13)):
        with pytest.raises(design.DesignError, match="row weights"):
            DiscreteMRAC(Ad, Bd, Cd, [-1, 1], MracConfig(interactor_degree=2), row_weights=bad)
    with pytest.raises(design.DesignError, match="dead_zone"):
        DiscreteMRAC(NOMINAL.A, NOMINAL.B, C, [-1, 1], MracConfig(dead_zone=-1.0))
    with pytest.raises(design.DesignError, match="interactor_degree"):
        DiscreteMRAC(NOMINAL.A, NOMINAL.B, C, [-1, 1], MracConfig(interactor_degree=0))
