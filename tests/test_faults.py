"""Each fault kind changes exactly what it should (GTM plant core, no bus)."""


import numpy as np
import pytest

from ftc_bus import dialect
from ftc_stack import scenario as scenario_mod
from plant_service import fault_commands
from plant_service.core import PlantCore
from plant_service.faults import ActuatorFault, FaultManager, ScheduledFault, SensorFault
from plant_service.gtm.actuators import SERVO_SURFACES
from plant_service.gtm_plant import NonlinearGTM
from plant_service.trim import fault_manager_for

T = 0.02
M = dialect.load()
CHANNELS = ("theta_rad", "q_radps", "airspeed_ftps", "psi_rad", "p_radps", "r_radps", "altitude_ft")


@pytest.fixture(scope="module")
def plant():
    return NonlinearGTM(T, parameter_set="2009", eas_kts=90.0, altitude_ft=800.0)


def core_with(plant, *faults, seed=0):
    manager = FaultManager(plant.damage_cases, list(faults), SERVO_SURFACES, CHANNELS)
    return PlantCore(plant, manager, seed=seed)


def fly(core, u, seconds):
    for _ in range(int(round(seconds / T))):
        core.sample()
        core.advance(u)


def servo(core, name):
    return core.x.servo_position[SERVO_SURFACES.index(name)]


def test_locked_elevator_segment_no_longer_answers_commands(plant):
    core = core_with(plant, ScheduledFault(0, "actuator", "ELLOB", ActuatorFault("lock")))
    locked_at = servo(core, "ELLOB")
    u = plant.u_trim.copy()
    u[0] += 3.0
    fly(core, u, 0.5)
    assert servo(core, "ELLOB") == pytest.approx(locked_at)
    assert servo(core, "ELLIB") == pytest.approx(plant.u_trim[0] + 3.0, abs=0.01)


def test_hard_over_float_and_clear(plant):
    core = core_with(plant, ScheduledFault(0, "actuator", "RUDU", ActuatorFault("hard_over", 1.0)),
                     ScheduledFault(0, "actuator", "AILL", ActuatorFault("float")),
                     ScheduledFault(int(0.6e6), "actuator", "RUDU", None))
    u = plant.u_trim.copy()
    u[1] = 5.0                                          # aileron: AILL commanded −5°
    fly(core, u, 0.5)
    assert servo(core, "RUDU") == pytest.approx(30.0) and servo(core, "RUDL") == pytest.approx(u[2], abs=0.01)
    assert servo(core, "AILL") == pytest.approx(0.0, abs=0.01) and servo(core, "AILR") == pytest.approx(5.0, abs=0.01)
    fly(core, u, 0.5)                                   # RUDU cleared at 0.6 s: back to the command
    assert servo(core, "RUDU") == pytest.approx(u[2], abs=0.01)


def test_loss_of_effectiveness_scales_the_surface_aerodynamics(plant):
    x, controls = plant.trim.x, plant.controls(plant.u_trim)
    more = dict(controls, ELROB=controls["ELROB"] + 2.0)
    full = plant.gtm.derivative(x, more) - plant.gtm.derivative(x, controls)
    half = plant.gtm.derivative(x, more, 0, {"ELROB": 0.5}) - plant.gtm.derivative(x, controls, 0, {"ELROB": 0.5})
    np.testing.assert_allclose(half[4], 0.5 * full[4], rtol=1e-6)          # q̇ from that segment halves
    assert abs(full[4]) > 1e-3


def test_biased_pitch_sensor_is_off_by_the_bias_but_the_true_state_is_not(plant):
    clean, biased = core_with(plant), core_with(plant, ScheduledFault(0, "sensor", "theta_rad", SensorFault(bias=0.01)))
    for core in (clean, biased):
        fly(core, plant.u_trim, 0.4)
    assert biased.sample().theta_rad - clean.sample().theta_rad == pytest.approx(0.01, abs=1e-12)
    np.testing.assert_array_equal(biased.x.rigid, clean.x.rigid)


def test_sensor_gain_signal_drift_stuck_and_noise(plant):
    t_on = int(0.2e6)
    fault = SensorFault(gain=0.9, bias=0.2, signal_bias=0.05, signal_freq_radps=3.0, drift_per_s=0.1)
    core = core_with(plant, ScheduledFault(t_on, "sensor", "q_radps", fault),
                     ScheduledFault(t_on, "sensor", "airspeed_ftps", SensorFault(stuck=True)),
                     ScheduledFault(0, "sensor", "psi_rad", SensorFault(noise_std=0.01)), seed=4)
    u = plant.u_trim.copy()
    u[0] -= 2.0                                         # pitch up: q and airspeed change
    readings, truth, stuck_at = [], [], None
    for k in range(60):
        s = core.sample()
        true_q = core.x.sensed[0][4]
        if k * T * 1e6 >= t_on:
            t = k * T
            expected = 0.9 * true_q + 0.2 + 0.05 * np.sin(3.0 * t) + 0.1 * (t - t_on / 1e6)
            assert s.q_radps == pytest.approx(expected, abs=1e-12)
            stuck_at = s.airspeed_ftps if stuck_at is None else stuck_at
            assert s.airspeed_ftps == stuck_at
        readings.append(s.psi_rad)
        truth.append(core.model.sensors(core.x)["psi_rad"])
        core.advance(u)
    noise = np.array(readings) - np.array(truth)
    assert 0.005 < noise.std() < 0.02
    again = core_with(plant, ScheduledFault(0, "sensor", "psi_rad", SensorFault(noise_std=0.01)), seed=4)
    assert again.sample().psi_rad == readings[0]          # seeded: reproducible


def test_unknown_targets_are_refused(plant):
    with pytest.raises(ValueError, match="no actuator 'FLAP9'"):
        core_with(plant, ScheduledFault(0, "actuator", "FLAP9", ActuatorFault("lock")))
    manager = FaultManager(plant.damage_cases, [], SERVO_SURFACES, CHANNELS)
    assert manager.request(ScheduledFault(0, "sensor", "warp_factor", SensorFault(bias=1.0))) == 3
    with pytest.raises(ValueError, match="loss of effectiveness"):
        ActuatorFault("loss", 1.5)


def test_inject_failure_capability_table():
    servo = lambda t, v=0.0: fault_commands.translate(M, M.FAILURE_UNIT_SYSTEM_SERVO, t, 1, v, SERVO_SURFACES)  # noqa: E731
    assert servo(M.FAILURE_TYPE_STUCK).fault == ActuatorFault("lock") and servo(M.FAILURE_TYPE_STUCK).target == "ELLOB"
    assert servo(M.FAILURE_TYPE_WRONG, -1).fault == ActuatorFault("hard_over", -1.0)
    assert servo(M.FAILURE_TYPE_SLOW, 0.3).fault == ActuatorFault("loss", 0.3)
    assert servo(M.FAILURE_TYPE_OK).fault is None
    gyro = fault_commands.translate(M, M.FAILURE_UNIT_SENSOR_GYRO, M.FAILURE_TYPE_WRONG, 2, 0.05, SERVO_SURFACES)
    assert gyro.target == "q_radps" and gyro.fault == SensorFault(bias=0.05)
    for args in [(M.FAILURE_UNIT_SYSTEM_BATTERY, M.FAILURE_TYPE_OFF, 1),
                 (M.FAILURE_UNIT_SYSTEM_SERVO, M.FAILURE_TYPE_STUCK, 17),
                 (M.FAILURE_UNIT_SENSOR_GYRO, M.FAILURE_TYPE_DELAYED, 1)]:
        with pytest.raises(fault_commands.Unsupported):
            fault_commands.translate(M, *args, 0.0, SERVO_SURFACES)


def test_scenario_fault_schedule():
    text = scenario_mod.variant_text(scenario_mod.DEFAULT_SCENARIO.with_name("case1_gtm_ideal.toml"))
    text += ('\n[[faults]]\nkind = "actuator"\nsurface = "ELROB"\nmode = "hard_over"\nvalue = -1.0\nat_s = 10.0\n'
             'clear_s = 12.0\n\n[[faults]]\nkind = "sensor"\nchannel = "theta_rad"\nbias = 0.01\nat_s = 5.0\n')
    sc = scenario_mod.parse(text)
    assert [e.target for e in sc.faults] == ["ELROB", "theta_rad"]
    manager = fault_manager_for(sc.plant_config(),
                                NonlinearGTM(T, parameter_set="2009", eas_kts=90.0, ideal_actuators=True))
    manager.at_sample(int(11e6))
    assert set(manager.active.actuators) == {"ELROB"} and set(manager.active.sensors) == {"theta_rad"}
    manager.at_sample(int(12e6))
    assert manager.active.actuators == {} and manager.active_damage == 0
    bad = text.replace('mode = "hard_over"', 'mode = "explode"')
    with pytest.raises(scenario_mod.ScenarioError, match=r"faults\[1\].*mode"):
        scenario_mod.parse(bad)


def test_constant_headwind_raises_the_airspeed_reading_and_turbulence_is_seeded():
    from plant_service.faults import Wind
    plant = NonlinearGTM(T, parameter_set="2009", eas_kts=90.0, ideal_actuators=True, seed=7)   # heading east
    core = PlantCore(plant, FaultManager(plant.damage_cases, [ScheduledFault(0, "wind", "air", Wind(east_ftps=-10.0))],
                                         SERVO_SURFACES, CHANNELS, supports_wind=True))
    calm = core.model.sensors(core.x)["airspeed_ftps"]
    core.sample()
    core.advance()
    assert core.sample().airspeed_ftps == pytest.approx(calm + 10.0, abs=0.1)

    def gusts(seed):
        p = NonlinearGTM(T, parameter_set="2009", eas_kts=90.0, ideal_actuators=True, seed=seed)
        c = PlantCore(p, FaultManager(p.damage_cases, [ScheduledFault(0, "wind", "air", Wind(sigma_w_ftps=3.0,
                                                                                             scale_length_ft=150.0))],
                                      SERVO_SURFACES, CHANNELS, supports_wind=True))
        w = []
        for _ in range(int(3 / T)):
            c.sample()
            c.advance()
            w.append(c.x.gust_ftps[2])
        return np.array(w)

    first, again, other = gusts(1), gusts(1), gusts(2)
    np.testing.assert_array_equal(first, again)
    assert not np.array_equal(first, other) and first.std() > 0.5      # gusts reach the airframe


def test_a_periodic_gust_oscillates_the_airspeed_reading_at_its_frequency():
    """Chapter 9's disturbance on the nonlinear GTM: a ±6 ft/s headwind at 2 rad/s (heading east)."""
    from plant_service.faults import Wind
    plant = NonlinearGTM(T, parameter_set="2009", eas_kts=90.0, ideal_actuators=True)
    gust = Wind(periodic_east_ftps=-6.0, periodic_freq_radps=2.0)
    core = PlantCore(plant, FaultManager(plant.damage_cases, [ScheduledFault(0, "wind", "air", gust)],
                                         SERVO_SURFACES, CHANNELS, supports_wind=True))
    calm = core.model.sensors(core.x)["airspeed_ftps"]
    t, airspeed = [], []
    for _ in range(int(np.pi / T)):                      # one period, open loop (the aircraft barely moves)
        sample = core.sample()
        t.append(sample.time_usec / 1e6)
        airspeed.append(sample.airspeed_ftps - calm)
        core.advance()
    fit, *_ = np.linalg.lstsq(np.column_stack([np.sin(2.0 * np.array(t)), np.cos(2.0 * np.array(t))]),
                              np.array(airspeed), rcond=None)
    assert fit == pytest.approx([6.0, 0.0], abs=0.3)     # in phase with sin(ω t) of the simulated time


def test_redundant_sensors_vote_and_one_failed_copy_shifts_the_vote_by_its_weight(plant):
    weights = (0.5, 0.3, 0.2)
    channels = CHANNELS + ("theta_rad#1", "theta_rad#2", "theta_rad#3")
    fault = ScheduledFault(0, "sensor", "theta_rad#2", SensorFault(bias=0.1))
    voted = PlantCore(plant, FaultManager(plant.damage_cases, [fault], SERVO_SURFACES, channels),
                      redundant_sensors={"theta_rad": weights})
    clean = core_with(plant)
    assert voted.sample().theta_rad - clean.sample().theta_rad == pytest.approx(0.3 * 0.1, abs=1e-12)
    with pytest.raises(ValueError, match="sum to 1"):
        PlantCore(plant, FaultManager(plant.damage_cases), redundant_sensors={"theta_rad": (0.5, 0.2)})
    sc = scenario_mod.parse(scenario_mod.variant_text() + '\n[sensors]\nredundant = { theta_rad = [0.5, 0.3, 0.2] }\n')
    assert sc.redundant_sensors == {"theta_rad": weights}


def test_dryden_turbulence_has_the_requested_intensities():
    from plant_service.faults import Wind
    from plant_service.gtm import turbulence
    wind = Wind(sigma_u_ftps=2.0, sigma_v_ftps=3.0, sigma_w_ftps=4.0, scale_length_ft=300.0)
    rng, state, gusts = np.random.default_rng(0), np.zeros(turbulence.N_STATES), []
    for _ in range(100_000):                             # 500 s at 5 ms: ~250 correlation times
        state, gust = turbulence.step(state, wind, 150.0, 0.005, rng)
        gusts.append(gust)
    np.testing.assert_allclose(np.array(gusts).std(axis=0), [2.0, 3.0, 4.0], rtol=0.1)


def test_sensor_fault_project_command():
    from ftc_bus.messages import PlantState
    channels = PlantState.channels()
    theta = channels.index("theta_rad")
    f = fault_commands.sensor_command((theta, 1.0, 0.02, 0.0, 0.0, 0.0, 0.0), channels)
    assert f.target == "theta_rad" and f.fault == SensorFault(bias=0.02)
    assert fault_commands.sensor_command((theta, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0), channels).fault is None
    for bad in [(99, 1, 0, 0, 0, 0, 0), (theta, -1.0, 0, 0, 0, 0, 0), (1.5, 1, 0, 0, 0, 0, 0)]:
        with pytest.raises(fault_commands.Unsupported):
            fault_commands.sensor_command(bad, channels)


def test_spoiler_hard_over_deploys_it_and_rolls_the_aircraft(plant):
    core = core_with(plant, ScheduledFault(0, "actuator", "SPLLOB", ActuatorFault("hard_over", 1.0)))
    fly(core, plant.u_trim, 0.5)
    assert servo(core, "SPLLOB") == pytest.approx(45.0) and servo(core, "SPLROB") == 0.0
    assert core.sample().p_radps < -0.05            # left-wing spoiler up: rolls left


def test_wind_project_command():
    from plant_service.faults import Wind
    f = fault_commands.wind_command((0.0, -10.0, 0.0, 1.0, 1.0, 2.0, 0.0))
    assert f.kind == "wind" and f.fault == Wind(east_ftps=-10.0, sigma_u_ftps=1.0, sigma_v_ftps=1.0, sigma_w_ftps=2.0)
    assert fault_commands.wind_command((0.0,) * 7).fault is None
    with pytest.raises(fault_commands.Unsupported):
        fault_commands.wind_command((0, 0, 0, -1.0, 0, 0, 0))
