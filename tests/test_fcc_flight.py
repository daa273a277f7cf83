"""The configurable FCC (fcc_service.controller): the `flight` configuration's control law alone
(no bus) on the realistic nonlinear GTM, and over the bus through a one-scenario campaign."""

import dataclasses
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from fcc_service import design
from fcc_service.controller import FlightController, LoopConfig
from fcc_service.mrac import MracConfig
from ftc_stack import offline
from ftc_stack import scenario as scenario_mod
from plant_service.trim import model_for, operating_point

ROOT = Path(__file__).resolve().parents[1]
FLIGHT = ROOT / "ftc_stack" / "scenarios" / "flight_gtm.toml"


@pytest.fixture(scope="module")
def flight_scenario():
    return scenario_mod.load(FLIGHT)


@pytest.fixture(scope="module")
def flight_op(flight_scenario):
    return operating_point(model_for(flight_scenario.plant_config()))


def test_flight_design_model_has_the_delay_and_three_channels(flight_scenario, flight_op):
    ctl = FlightController(flight_op, flight_scenario.loop, flight_scenario.fcc)
    assert ctl.input_names == ("elevator_deg", "rudder_deg", "aileron_deg")
    assert ctl.delay_samples == 1 and ctl.mrac.degree == 2
    assert ctl.mrac.Theta.shape == (9 + 3 + 3 + 1, 3)            # ω = [Δx, Δu(k−1), r, 1]
    assert ctl.mrac.held_rows == [9, 10, 11]                      # the gains of Δu(k−1)
    # the delayed command in the regressor is the one sent (after the limits)
    x0 = flight_op.x0.copy()
    step = ctl.step(x0, np.array([0.5, 0.0, 0.0]), ctl.airspeed0_ftps)   # a huge pitch demand
    sent = np.array([step.commands[n] for n in ctl.input_names])
    assert step.saturated and np.array_equal(ctl._delayed[0], sent - ctl.u0)


def test_autothrottle_adds_thrust_when_slow_and_stays_in_range(flight_scenario, flight_op):
    ctl = FlightController(flight_op, flight_scenario.loop, flight_scenario.fcc)
    x0 = flight_op.x0.copy()
    trim = flight_op.trim_command["throttle_frac"]
    slow = ctl.step(x0, np.zeros(3), ctl.airspeed0_ftps - 5.0).commands["throttle_frac"]
    assert slow == pytest.approx(trim + 0.03 * 5.0 + 0.005 * 5.0 * 0.03)
    very_slow = ctl.step(x0, np.zeros(3), ctl.airspeed0_ftps - 500.0).commands["throttle_frac"]
    assert very_slow == 1.0
    held = FlightController(flight_op, dataclasses.replace(flight_scenario.loop, autothrottle_kp_per_ftps=0.0,
                                                           autothrottle_ki_per_ft=0.0), flight_scenario.fcc)
    assert held.step(x0, np.zeros(3), 100.0).commands["throttle_frac"] == trim


def test_bad_configurations_are_refused(flight_op):
    with pytest.raises(design.DesignError, match="fcc.inputs"):
        FlightController(flight_op, LoopConfig(inputs=("elevator_deg", "spoiler_deg")), MracConfig())
    # two outputs that are one: the design conditions fail, and the message names which
    with pytest.raises(design.DesignError, match=r"^\(A\d\)"):
        FlightController(flight_op, LoopConfig(outputs=("theta_rad", "theta_rad")), MracConfig())
    with pytest.raises(design.DesignError, match="must be distinct"):
        FlightController(flight_op, LoopConfig(inputs=("elevator_deg", "elevator_deg")), MracConfig())


def test_heading_loop_banks_against_the_heading_error(flight_scenario, flight_op):
    """A heading 0.01 rad right of the reference (eψ > 0) asks for a left bank: the bank reference
    moves by −(kψ eψ + kI Σ eψ T), from the sample after the error is seen."""
    loop = dataclasses.replace(flight_scenario.loop, heading_to_bank_kp=2.0, heading_to_bank_ki_per_s=0.5)
    ctl = FlightController(flight_op, loop, flight_scenario.fcc)
    plain = FlightController(flight_op, dataclasses.replace(loop, heading_to_bank_kp=0.0, heading_to_bank_ki_per_s=0.0),
                             flight_scenario.fcc)
    x = flight_op.x0.copy()
    x[flight_op.state_names.index("psi_rad")] += 0.01
    corrections, aileron_difference = [], []
    for _ in range(6):
        a, b = ctl.step(x, np.zeros(3), ctl.airspeed0_ftps), plain.step(x, np.zeros(3), plain.airspeed0_ftps)
        corrections.append(ctl.bank_from_heading_rad)
        aileron_difference.append(a.commands["aileron_deg"] - b.commands["aileron_deg"])
    T = ctl.period_s
    assert corrections == pytest.approx([0.0] + [-(2.0 * 0.01 + 0.5 * 0.01 * T * k) for k in range(1, 6)], rel=1e-9)
    assert plain.bank_from_heading_rad == 0.0 and aileron_difference[0] == 0.0
    assert any(d != 0.0 for d in aileron_difference[1:])          # the roll channel acts on it
    with pytest.raises(design.DesignError, match="heading_to_bank_kp"):
        FlightController(flight_op, dataclasses.replace(loop, heading_to_bank_kp=-1.0), flight_scenario.fcc)
    with pytest.raises(design.DesignError, match="psi_rad in exactly one output"):
        FlightController(flight_op, dataclasses.replace(loop, outputs=(
            "theta_rad + 0.3*q_radps", "psi_rad + 0.3*r_radps", "phi_rad + 0.3*p_radps + 0.1*psi_rad")),
                         flight_scenario.fcc)
    with pytest.raises(design.DesignError, match="unknown state 'alpha'"):
        FlightController(flight_op, dataclasses.replace(loop, adaptation_weights=(("alpha", 0.1),)),
                         flight_scenario.fcc)
    with pytest.raises(design.DesignError, match=r"w_b_ftps: must be in \(0, 1\]"):
        FlightController(flight_op, dataclasses.replace(loop, adaptation_weights=(("w_b_ftps", 0.0),)),
                         flight_scenario.fcc)


def _fly(sc, duration_s, **loop_changes):
    sc = dataclasses.replace(sc, duration_s=duration_s, loop=dataclasses.replace(sc.loop, **loop_changes))
    return offline.run(sc, through_codec=False, detector=False)


def _aileron_tv_per_s(run, start_s: float) -> float:
    after = run.time_s >= start_s
    return float(np.abs(np.diff(run.u[after, 2])).sum() / (run.time_s[-1] - start_s))


def test_flight_configuration_holds_the_wing_tip_loss_and_held_delay_gains_prevent_ringing(flight_scenario):
    """Realistic GTM, 25 % wing tip at 30 s, 60 s: the `flight` configuration keeps every surface
    off its limit, the bank within 10° and the aileron quiet; with the gains of Δu(k−1) adapted the
    aileron rings in bursts (measured: 23°/s of total variation in the 5 s after the damage and
    ~80°/s from 50 s, against 2.4 and 0.05°/s held)."""
    held = _fly(flight_scenario, 60.0)
    phi_deg = np.degrees(held.y[:, 2])                        # φ + 0.3 p, close to φ
    assert np.all(np.isfinite(held.y))
    assert np.abs(phi_deg).max() < 10.0
    assert np.abs(held.u[:, 2]).max() < 19.9 and np.abs(held.u[:, 0]).max() < 19.9
    adapted = _fly(flight_scenario, 60.0, adapt_delay_gains=True)
    assert _aileron_tv_per_s(adapted, 30.0) > 10 * _aileron_tv_per_s(held, 30.0)


@pytest.mark.slow
def test_flight_campaign_over_the_bus_records_the_roll_channel(tmp_path):
    text = (ROOT / "campaigns" / "fcc_flight.toml").read_text()
    head = text[:text.index("[defaults.expect]")].replace('controllers = ["adaptive", "fixed"]',
                                                          'controllers = ["adaptive"]')
    head = head.replace("duration_s = 180.0", "duration_s = 8.0")
    path = tmp_path / "flight.toml"
    path.write_text(head + '[[scenarios]]\nname = "short"\n'
                    '[[scenarios.faults]]\nkind = "damage"\ncase = 4\nat_s = 4.0\n'
                    # damage during the start-up bank
                    "[scenarios.expect]\nfinished = true\nmax_bank_deg = 15.0\nsurfaces_within_limits = true\n")
    proc = subprocess.run([sys.executable, "-m", "ftc_stack.cli", "campaign", "run", str(path), "--out",
                           str(tmp_path / "out"), "--no-progress"], capture_output=True, text=True, timeout=600,
                          cwd=ROOT)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    report = json.loads((tmp_path / "out" / "report.json").read_text())
    m = report["scenarios"][0]["metrics"]
    assert set(m["tracking_rms_deg"]) == {"theta", "psi", "phi"}
    assert m["samples_recorded"] == round(8.0 / 0.03) + 1          # t = 0 … the closing sample
    assert m["command_tv_per_s_deg"]["aileron"] > 0 and m["max_airspeed_deviation_kts"] < 5.0
    with np.load(tmp_path / "out" / report["scenarios"][0]["dir"] / "telemetry.npz") as tel:
        throttle = tel["surfaces/throttle_frac/v"]
    assert throttle.size == m["samples_recorded"] and np.ptp(throttle) > 0     # the autothrottle worked
