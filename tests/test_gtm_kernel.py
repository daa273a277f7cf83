"""The compiled GTM plant (plant_service.gtm.kernel, .sample_step) against its readable NumPy
oracle (plant_service.gtm.reference): the same equations, to 1e-10 relative."""

import math

import numpy as np
import pytest

from ftc_bus.messages import PlantState
from plant_service.core import PlantCore
from plant_service.faults import ActuatorFault, FaultManager, ScheduledFault, SensorFault, Wind
from plant_service.gtm import aero, reference
from plant_service.gtm.actuators import SERVO_SURFACES
from plant_service.gtm_plant import GtmState, NonlinearGTM

T = 0.02


class ReferenceGTM(NonlinearGTM):
    """The plant with its sample integrated by the NumPy oracle instead of the kernel."""

    def step(self, x, u, faults):
        return GtmState(reference.step(self, x.vector, u, faults, self._rng), self.layout)


def _random_controls(rng):
    controls = {name: float(rng.uniform(-15, 15)) for name in aero.SURFACES if name not in ("GEAR", "STAB")}
    controls.update(STAB=float(rng.uniform(-2, 2)), GEAR=float(rng.integers(0, 2)),
                    throttle_left_pct=float(rng.uniform(10, 90)), throttle_right_pct=float(rng.uniform(10, 90)))
    return controls


@pytest.mark.parametrize("parameter_set", ["v1308", "2009"])
def test_derivative_equals_the_reference_across_the_envelope(parameter_set):
    """Random states (α −5..40°, β ±20°, rates to 1 rad/s), surfaces, throttles, gear, every damage
    case, loss gains and wind: ẋ equal to 1e-10 relative (1e-12 absolute near zero)."""
    plant = NonlinearGTM(T, parameter_set=parameter_set, ideal_actuators=True)
    rng = np.random.default_rng(7)
    worst = 0.0
    for k in range(300):
        x = plant.trim.x.copy()
        speed, alpha, beta = rng.uniform(80, 250), math.radians(rng.uniform(-5, 40)), math.radians(rng.uniform(-20, 20))
        x[:3] = speed * np.array([math.cos(alpha) * math.cos(beta), math.sin(beta), math.sin(alpha) * math.cos(beta)])
        x[3:6] = rng.uniform(-1, 1, 3)
        x[8] = rng.uniform(0, 40000)
        x[9:12] = rng.uniform(-1, 1, 3)
        case = k % 7
        gains = {name: float(rng.uniform(0, 1)) for name in rng.choice(SERVO_SURFACES, 3, replace=False)}
        wind = rng.normal(0, 10, 3)
        controls = _random_controls(rng)
        compiled = plant.gtm.derivative(x, controls, case, gains, wind)
        oracle = reference.derivative(plant.gtm, x, controls, case, gains, wind)
        np.testing.assert_allclose(compiled, oracle, rtol=1e-10, atol=1e-12)
        worst = max(worst, float(np.max(np.abs(compiled - oracle) / np.maximum(np.abs(oracle), 1e-12))))
    assert worst < 1e-10


def _faulted_schedule():
    """Turbulence and a steady wind, then the wing-tip damage, a locked rudder segment, an elevator
    segment's loss of effectiveness, a θ sensor bias and an inboard elevator hard-over."""
    return [ScheduledFault(0, "wind", "wind", Wind(north_ftps=5.0, sigma_u_ftps=1.0, sigma_v_ftps=1.0,
                                                   sigma_w_ftps=1.0)),
            ScheduledFault(20_000_000, "damage", "damage", 4),
            ScheduledFault(50_000_000, "actuator", "RUDU", ActuatorFault("lock")),
            ScheduledFault(80_000_000, "actuator", "ELLOB", ActuatorFault("loss", 0.5)),
            ScheduledFault(110_000_000, "sensor", "theta_rad", SensorFault(bias=0.01)),
            ScheduledFault(140_000_000, "actuator", "ELRIB", ActuatorFault("hard_over", -1.0))]


def _stabilizing_law(reading: PlantState, plant) -> np.ndarray:
    """A plain PD on θ, φ and r about trim, on the (faulty) sensor readings: keeps the damaged
    aircraft flying so that 180 s compare states, not a tumble."""
    elevator, aileron, rudder, throttle = plant.u_trim
    return np.array([elevator + math.degrees(reading.theta_rad - plant.trim.x[10])
                     + 0.5 * math.degrees(reading.q_radps),
                     aileron + math.degrees(reading.phi_rad) + 0.5 * math.degrees(reading.p_radps),
                     rudder + 0.5 * math.degrees(reading.r_radps),
                     throttle + 0.01 * (plant.trim.x[0] - reading.u_b_ftps)])


def _fly(model_class, seconds, schedule, **plant_options):
    plant = model_class(T, seed=3, **plant_options)
    faults = FaultManager(plant.damage_cases, schedule, SERVO_SURFACES, PlantState.channels(), supports_wind=True)
    core = PlantCore(plant, faults, seed=3)
    states, readings = [], []
    for _ in range(int(round(seconds / T))):
        reading = core.sample()
        readings.append([getattr(reading, name) for name in PlantState.channels()])
        core.advance(_stabilizing_law(reading, plant))
        states.append(core.x.vector)
    return np.array(states), np.array(readings)


def _relative_deviation(compiled, oracle):
    """Largest |compiled − oracle| per entry, relative to that entry's largest magnitude in flight."""
    scale = np.maximum(np.abs(oracle).max(axis=0), 1e-9)
    return float(np.max(np.abs(compiled - oracle) / scale))


@pytest.mark.slow
@pytest.mark.timeout(900)             # the NumPy oracle alone flies it for 3-4 min, longer beside other tests
def test_a_180_s_faulted_turbulent_flight_equals_the_reference():
    """Damage, actuator lock, loss and hard-over, a sensor bias and turbulence: every sample's whole
    plant state (rigid body, servos, delay lines, filters) and every reading to 1e-10."""
    compiled_states, compiled_readings = _fly(NonlinearGTM, 180.0, _faulted_schedule())
    oracle_states, oracle_readings = _fly(ReferenceGTM, 180.0, _faulted_schedule())
    assert np.all(np.isfinite(oracle_states))
    # it flew the faults
    assert np.degrees(np.abs(oracle_readings[:, PlantState.channels().index("phi_rad")]).max()) > 5.0
    assert _relative_deviation(compiled_states, oracle_states) < 1e-10
    assert _relative_deviation(compiled_readings, oracle_readings) < 1e-10


@pytest.mark.slow
def test_actuator_nonlinearities_equal_the_reference():
    """Dead-zone, backlash and SJA (chapter 8) between servos and surfaces, 10 s with a rudder-segment
    float and turbulence: the same states as the oracle."""
    options = dict(dead_zone_deg={"ELLOB": 0.5}, backlash_deg={"ELLIB": [-0.3, 0.6]}, sja={"RUDL": [2.0, 1.0]})
    schedule = [ScheduledFault(0, "wind", "wind", Wind(sigma_u_ftps=2.0, sigma_v_ftps=2.0, sigma_w_ftps=2.0)),
                ScheduledFault(2_000_000, "actuator", "AILL", ActuatorFault("float"))]
    compiled, _ = _fly(NonlinearGTM, 10.0, schedule, **options)
    oracle, _ = _fly(ReferenceGTM, 10.0, schedule, **options)
    assert _relative_deviation(compiled, oracle) < 1e-10
