"""The nonlinear GTM as the plant's model: ZOH sampling, discretise-then-linearise, hold at trim."""


import json

import numpy as np
import pytest
from scipy.linalg import expm

from ftc_aircraft.operating_point import OperatingPoint
from plant_service.core import PlantCore
from plant_service.faults import NO_FAULTS, FaultManager
from plant_service.gtm import trim as gtm_trim
from plant_service.gtm_plant import INPUT_NAMES, NonlinearGTM
from plant_service.trim import operating_point

T = 0.02


@pytest.fixture(scope="module")
def plant():
    return NonlinearGTM(T, parameter_set="2009", eas_kts=90.0, altitude_ft=800.0, gamma_deg=1.0)


def test_discrete_linearization_at_equilibrium_is_the_zoh_of_the_continuous_one(plant):
    """Prop. 7.2.1: at an equilibrium A = e^{Ac T}, B = ∫0^T e^{Ac τ} dτ Bc and f0 = 0 ((7.2.10)–(7.2.17)).

    Equal to 1e-4 relative except for the roll row and the p, r columns: the rate-term blend
    (AERO_MODEL.md §4) switches case as soon as p or r leaves 0 during the sample, so f is only
    piecewise smooth at p = q = r = 0 and e.g. ṗ/r of the flow differs from e^{Ac T} by ~1 %.
    """
    x0, u0 = plant.trim.x, plant.u_trim
    Ad, Bd, f0 = plant.discrete_jacobians(x0, u0)
    groups = {name: {k: v for k, v in plant.controls(np.eye(4)[i]).items() if v}
              for i, name in enumerate(INPUT_NAMES)}
    Ac, Bc, fc = gtm_trim.jacobians(plant.gtm, x0, plant.controls(u0), groups)
    n, m = Bc.shape
    aug = np.zeros((n + m, n + m))
    aug[:n, :n], aug[:n, n:] = Ac, Bc
    phi = expm(aug * T)
    np.testing.assert_allclose(Ad, phi[:n, :n], rtol=0.02, atol=1e-4)
    np.testing.assert_allclose(Bd, phi[:n, n:], rtol=0.02, atol=1e-4)
    smooth_rows = [i for i in range(n) if i != 3]                     # away from the blend: tight
    smooth_cols = [j for j in range(n) if j not in (3, 5)]            # not p, r
    np.testing.assert_allclose(Ad[np.ix_(smooth_rows, smooth_cols)], phi[np.ix_(smooth_rows, smooth_cols)],
                               rtol=1e-4, atol=1e-7)
    # trimmed (residual < 1e-6), but climbing at γ = 1°: density falls over the sample, f0 is tiny, not 0
    assert np.abs(fc[:6]).max() < 1e-6 and np.abs(f0[[0, 1, 2, 3, 4, 5, 9, 10]]).max() < 1e-5


def test_operating_point_for_the_fcc(plant):
    op = operating_point(plant)
    assert op.design.relative_degrees == (1, 1)                           # Thm 7.2.1: ξm(z) = diag{z + ai}
    kp = op.C @ op.B
    np.testing.assert_allclose(np.diag(kp), T ** 2 / 2 * np.array([-1.086, -0.596]), rtol=0.05)   # (7.4.5)
    assert op.design.kp_leading_minor_signs == (-1, 1)
    assert set(op.trim_command) == set(INPUT_NAMES) and 0 < op.trim_command["throttle_frac"] < 1
    assert op.servos is not None and op.servos.surfaces[0] == "ELLOB" and op.servos.freq_hz[0] == 5.0
    assert OperatingPoint.from_dict(json.loads(json.dumps(op.to_dict()))).to_dict() == op.to_dict()


def test_held_trim_stays_put_and_damage_pushes_it_away():
    plant = NonlinearGTM(T, parameter_set="2009", eas_kts=90.0, altitude_ft=800.0, gamma_deg=0.0)   # level
    core = PlantCore(plant, FaultManager(plant.damage_cases))
    start = core.sample().vector()
    for _ in range(int(5 / T)):
        core.sample()
        core.advance()
    drift = np.abs(core.sample().vector() - start)
    assert drift[[3, 7]].max() < 1e-6 and drift[0] < 1e-4            # θ, φ [rad], u [ft/s]
    damaged = PlantCore(plant, FaultManager(plant.damage_cases))
    damaged.faults.request_damage(4)                                     # 25 % left wing off
    for _ in range(int(1 / T)):
        damaged.sample()                                                 # applies due faults, as the node does
        damaged.advance()
    assert damaged.sample().phi_rad < -0.1                              # rolls left (docs/theory.md, F2)


def test_integration_step_must_divide_the_period():
    with pytest.raises(ValueError, match="divide"):
        NonlinearGTM(0.02, integration_step_s=0.015)


def test_free_rigid_body_conserves_energy_and_angular_momentum():
    """Aerodynamics and thrust off: a tumbling body under gravity. Over 60 s of RK4 at 10 ms the
    total energy and the inertial angular momentum are conserved to 1e-6 relative (documented bound)."""
    from plant_service.gtm.model import GTM, dcm_body_from_ned
    plant = NonlinearGTM(T, parameter_set="2009", ideal_actuators=True)
    plant.gtm = GTM("2009", aerodynamics=False, thrust=False)
    mass, _, inertia = plant.gtm.mass_properties()
    rigid = plant.trim.x.copy()
    rigid[3:6] = [0.8, -0.5, 1.2]                      # tumbling, rad/s
    rigid[8] = 20000.0                                 # high enough not to hit the ground in 60 s
    state = plant.initial_state().with_rigid(rigid)

    def invariants(state):
        omega = state[3:6]
        energy = 0.5 * mass * state[:3] @ state[:3] + 0.5 * omega @ inertia @ omega + mass * plant.gtm.g * state[8]
        return energy, dcm_body_from_ned(*state[9:12]).T @ (inertia @ omega)

    e0, h0 = invariants(state.rigid)
    for _ in range(int(60 / T)):
        state = plant.step(state, plant.u_trim, NO_FAULTS)
    e1, h1 = invariants(state.rigid)
    assert abs(e1 - e0) < 1e-6 * abs(e0)
    assert np.linalg.norm(h1 - h0) < 1e-6 * np.linalg.norm(h0)


@pytest.fixture(scope="module")
def realistic():
    return NonlinearGTM(T, parameter_set="2009", eas_kts=90.0, altitude_ft=800.0, gamma_deg=0.0)


def test_realistic_actuators_rate_and_position_limits(realistic):
    core = PlantCore(realistic, FaultManager(realistic.damage_cases))
    trim_state = core.sample()
    u = realistic.u_trim.copy()
    u[0] = 29.0                                         # elevator: past its +20° limit
    core.advance(u)
    assert core.sample().elevator_deg == trim_state.elevator_deg      # sensed at 5 ms: command not yet there
    core.advance(u)
    moved = core.sample().elevator_deg - trim_state.elevator_deg
    # sensed at 25 ms; moving since 5 ms (uplink delay) at the 300 °/s rate limit: 4 steps × 1.5°
    assert moved == pytest.approx(4 * 300.0 * 0.005)
    for _ in range(25):
        core.advance(u)
    assert core.sample().elevator_deg == pytest.approx(20.0)          # position limit


def test_realistic_actuators_follow_a_5_hz_first_order_lag(realistic):
    core = PlantCore(realistic, FaultManager(realistic.damage_cases))
    start = core.sample().rudder_deg
    u = realistic.u_trim.copy()
    u[2] += 1.0                                         # 1° rudder step: far from the rate limit
    response = []
    for _ in range(10):
        core.advance(u)
        response.append(core.sample().rudder_deg - start)
    # surfaces as sensed at kT: y(kT − 15 ms) with the command applied at 0 + 5 ms uplink delay
    tau = 1 / (2 * np.pi * 5)
    for k, value in enumerate(response, start=1):
        elapsed = max(0.0, k * T - 0.015 - 0.005)
        assert value == pytest.approx(1 - np.exp(-elapsed / tau), abs=0.02)


def test_held_trim_with_realistic_actuators_stays_put(realistic):
    core = PlantCore(realistic, FaultManager(realistic.damage_cases))
    start = core.sample().vector()
    for _ in range(int(2 / T)):
        core.sample()
        core.advance()
    assert np.abs(core.sample().vector() - start)[[3, 7]].max() < 1e-6


def test_engine_follows_the_throttle_through_its_lag(realistic):
    core = PlantCore(realistic, FaultManager(realistic.damage_cases))
    u = realistic.u_trim.copy()
    u[3] += 0.2                                        # +20 % throttle step
    lag = []
    for _ in range(int(12 / T)):
        core.advance(u)
        lag.append(float(realistic.lag_c @ core.x.engine_lag))
    from scipy import signal
    t = np.arange(len(lag) + 1) * T                          # lsim starts at t[0]: include t = 0
    _, unit_step = signal.step(signal.TransferFunction([-0.1474, 0.7314], [1, 1.336, 0.7314]), T=t)
    expected = 100 * realistic.u_trim[3] + 20.0 * unit_step[1:]
    np.testing.assert_allclose(lag, expected, atol=0.05)      # the spec's transfer function, to 0.05 %
    assert lag[0] < 100 * realistic.u_trim[3]                # right-half-plane zero: it dips first


def test_validity_reports_extrapolated_tables_and_divergence(realistic):
    x = realistic.initial_state()
    assert realistic.validity(x) is None
    steep = x.rigid.copy()
    steep[0], steep[2] = 50.0, 100.0                     # α ≈ 63°: inside the tables
    assert realistic.validity(x.with_rigid(steep)) is None
    steep[0], steep[2] = 10.0, -100.0                    # α ≈ −84°: extrapolated
    assert "extrapolated" in realistic.validity(x.with_rigid(steep))
    steep[4] = np.nan
    assert realistic.validity(x.with_rigid(steep)).startswith("diverged")


ELEVATORS = ("ELLOB", "ELLIB", "ELRIB", "ELROB")
IDEAL_2009 = dict(parameter_set="2009", eas_kts=90.0, altitude_ft=800.0, gamma_deg=1.0, ideal_actuators=True)


def fly_elevator(model, elevator_deg, seconds=4):
    """The state after `seconds` with the elevator command trim + elevator_deg[whole second]."""
    core = PlantCore(model, FaultManager(model.damage_cases))
    u = model.u_trim.copy()
    for k in range(int(seconds / T)):
        core.sample()
        u[0] = model.u_trim[0] + elevator_deg[int(k * T)]
        core.advance(u)
    return core.sample()


def test_a_dead_zone_between_servo_and_surface_swallows_small_commands():
    """The plant side of chapter 8: a ±1° dead-zone on every elevator segment (about trim). A 0.5°
    elevator doublet moves nothing; a 3° one moves the aircraft as a 2° one without the dead-zone;
    the servos' own sensors still read the command."""
    kw = IDEAL_2009
    dead = NonlinearGTM(T, dead_zone_deg={name: 1.0 for name in ELEVATORS}, **kw)
    free = NonlinearGTM(T, **kw)

    def fly(model, amplitude_deg):
        return fly_elevator(model, [amplitude_deg] * 2 + [-amplitude_deg] * 2)

    still, held = fly(dead, 0.5), fly(free, 0.0)
    np.testing.assert_allclose(still.vector(), held.vector(), atol=1e-9)
    assert abs(still.elevator_deg - (dead.u_trim[0] - 0.5)) < 1e-9             # the servo moved
    np.testing.assert_allclose(fly(dead, 3.0).vector(), fly(free, 2.0).vector(), atol=1e-9)
    assert np.abs(fly(free, 2.0).vector() - held.vector()).max() > 1e-2          # a 2° doublet is felt
    with pytest.raises(ValueError, match="b_l <= 0 <= b_r"):
        NonlinearGTM(T, dead_zone_deg={"ELLOB": [0.5, 1.0]}, **kw)
    with pytest.raises(ValueError, match="unknown servo"):
        NonlinearGTM(T, dead_zone_deg={"FLAP": 1.0}, **kw)


def test_an_sja_in_place_of_a_surface_gives_the_chapter_8_deflection():
    """(8.1.13) on the rudder: the command v about trim gives trim + θ2 − θ1/v; v at or below zero
    holds the deflection at its lowest, −SJA_LOWEST_DEG about trim; bad parameters are refused."""
    from plant_service import gtm_plant
    kw = dict(parameter_set="2009", eas_kts=90.0, altitude_ft=800.0, gamma_deg=1.0, ideal_actuators=True)
    jets = NonlinearGTM(T, sja={"RUDU": [3.0, 4.0], "RUDL": [3.0, 4.0]}, **kw)
    free = NonlinearGTM(T, **kw)

    def fly(model, rudder_deg):
        core = PlantCore(model, FaultManager(model.damage_cases))
        u = model.u_trim.copy()
        u[2] = model.u_trim[2] + rudder_deg
        for _ in range(int(1 / T)):
            core.sample()
            core.advance(u)
        return core.sample()

    np.testing.assert_allclose(fly(jets, 1.5).vector(), fly(free, 4.0 - 3.0 / 1.5).vector(), atol=1e-9)   # v = 1.5
    np.testing.assert_allclose(fly(jets, 0.0).vector(), fly(free, -gtm_plant.SJA_LOWEST_DEG).vector(), atol=1e-9)
    for bad, match in [({"RUDU": [0.0, 4.0]}, "θ1 > 0"), ({"FLAP": [1.0, 1.0]}, "unknown servo")]:
        with pytest.raises(ValueError, match=match):
            NonlinearGTM(T, sja=bad, **kw)
    with pytest.raises(ValueError, match="one nonlinearity per servo"):
        NonlinearGTM(T, sja={"RUDU": [1.0, 1.0]}, dead_zone_deg={"RUDU": 0.5}, **kw)


def test_a_backlash_holds_the_surface_until_the_servo_takes_up_the_gap():
    """A ±1° backlash on every elevator segment, starting centred at trim. Elevator commands about
    trim of +0.5°, +3°, +2.5°, 0° move the surfaces by 0°, +2°, +2° (held), +1° (dragged back): the
    aircraft flies as one without backlash given 0, 2, 2, 1. A dead-zone would give 0 for the last
    command; that difference is the memory."""
    kw = IDEAL_2009
    loose = NonlinearGTM(T, backlash_deg={name: 1.0 for name in ELEVATORS}, **kw)
    free = NonlinearGTM(T, **kw)
    fly = fly_elevator
    np.testing.assert_allclose(fly(loose, [0.5, 3.0, 2.5, 0.0]).vector(), fly(free, [0.0, 2.0, 2.0, 1.0]).vector(),
                               atol=1e-9)
    assert np.abs(fly(free, [0.0, 2.0, 2.0, 0.0]).vector() - fly(free, [0.0, 2.0, 2.0, 1.0]).vector()).max() > 1e-3
    with pytest.raises(ValueError, match=r"backlash_deg\['ELLOB'\]: need b_l <= 0 <= b_r"):
        NonlinearGTM(T, backlash_deg={"ELLOB": [0.5, 1.0]}, **kw)
    with pytest.raises(ValueError, match="one nonlinearity per servo"):
        NonlinearGTM(T, backlash_deg={"ELLOB": 0.5}, dead_zone_deg={"ELLOB": 0.5}, **kw)
