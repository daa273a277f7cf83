"""The plant's trim tool: writes the operating-point file, the one hand-over from the simulation
side to the flight side (x0, u0, T, outputs, the nominal sampled model and its design information)."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np

from fcc_service import design
from plant_service.linear_gtm import LinearGTM

MODELS = ("linear", "gtm")


def model_class(name: str):
    """The plant model class of a scenario's model name. The nonlinear GTM is imported here, when
    asked for: its numba kernels cost a process about a second to load, and the services flying
    the linear model (and those that never build a plant) need not pay it."""
    if name == "gtm":
        from plant_service.gtm_plant import NonlinearGTM
        return NonlinearGTM
    return LinearGTM


def build_model(name: str, period_s: float, **options):
    """A plant model by scenario name; `options` are the scenario's [plant] table."""
    if name not in MODELS:
        raise ValueError(f"unknown plant model {name!r}; known: {sorted(MODELS)}")
    try:
        return model_class(name)(period_s, **options)
    except TypeError as exc:
        raise ValueError(f"plant options for model {name!r}: {exc}") from None


def model_for(scenario):
    """The plant model a scenario flies."""
    options = dict(scenario.plant)
    if scenario.model == "gtm":
        options["seed"] = scenario.seed
    return build_model(scenario.model, scenario.period_s, **options)


def sensor_channels(scenario) -> tuple[str, ...]:
    """The fault targets among the sensors, in the order FTC_CMD_SET_SENSOR_FAULT indexes them:
    the published channels, then each redundant copy "channel#i"."""
    from ftc_bus.messages import PlantState

    channels = PlantState.channels()
    return channels + tuple(f"{c}#{i}" for c, w in scenario.redundant_sensors.items() for i in range(1, len(w) + 1))


def plant_core_for(scenario, model=None):
    """The plant core a scenario flies (its model, schedule, sensors and noise)."""
    from plant_service.core import PlantCore

    model = model or model_for(scenario)
    return PlantCore(model, fault_manager_for(scenario, model), seed=scenario.seed,
                     redundant_sensors=scenario.redundant_sensors, sensor_noise=scenario.sensor_noise)


def fault_manager_for(scenario, model):
    """The plant's fault manager with the scenario's schedule (onsets and clears)."""
    from plant_service.faults import FaultManager, ScheduledFault

    usec = lambda s: int(round(s * 1e6))  # noqa: E731
    schedule = []
    for d in scenario.damage:
        schedule.append(ScheduledFault(usec(d.at_s), "damage", "damage", d.case))
        if d.clear_s is not None:
            schedule.append(ScheduledFault(usec(d.clear_s), "damage", "damage", 0))
    for e in scenario.faults:
        schedule.append(ScheduledFault(usec(e.at_s), e.kind, e.target, e.fault))
        if e.clear_s is not None:
            schedule.append(ScheduledFault(usec(e.clear_s), e.kind, e.target, None))
    return FaultManager(model.damage_cases, schedule, getattr(model, "actuator_names", ()), sensor_channels(scenario),
                        supports_wind=getattr(model, "supports_wind", False))


def operating_point(model) -> dict:
    op = model.operating_point()
    A, B, C = (np.array(op[k]) for k in ("A", "B", "C"))
    kp = design.high_frequency_gain(A, B, C)
    op["design"] = {
        "interactor": "diag{z + a_i}",
        "relative_degrees": design.relative_degrees(A, B, C),
        "kp_leading_minor_signs": design.leading_minor_signs(kp),
        "surface_limits_deg": {"elevator_deg": [-30.0, 20.0], "aileron_deg": [-20.0, 20.0],
                               "rudder_deg": [-30.0, 30.0], "throttle_frac": [0.0, 1.0]},
    }
    return op


def input_columns(op: dict, names) -> tuple[np.ndarray, np.ndarray]:
    """(B restricted to the named inputs, their trim values u0) from an operating point: the columns
    of op["B_by_input"] (every plant input) or of op["B"] (its controlled inputs); inputs not in u0
    take the trim command. ValueError names an input the operating point does not have."""
    names = list(names)
    by_input = op.get("B_by_input") or dict(zip(op["input_names"], np.array(op["B"]).T.tolist()))
    unknown = [n for n in names if n not in by_input]
    if unknown or len(set(names)) != len(names):
        raise ValueError(f"inputs {names} must be distinct plant inputs of the operating point, {sorted(by_input)}")
    u0 = {**dict(op.get("trim_command", {})), **dict(zip(op["input_names"], op["u0"]))}
    return np.column_stack([by_input[n] for n in names]), np.array([u0.get(n, 0.0) for n in names])


def write(model, path: str | Path, scenario=None) -> dict:
    """The operating point of the model, with the scenario's scheduled operating-point changes
    (op["schedule"]: the trim each one moves to) when it has any."""
    op = operating_point(model)
    if scenario is not None and scenario.operating_points:
        op["schedule"] = schedule(scenario)
    Path(path).write_text(json.dumps(op, indent=1))
    return op


def schedule(scenario) -> list[dict]:
    """Each [[operating_points]] change with the trim it moves to (x0, trim_command, airspeed) and
    the sampled linearisation there (A, B_by_input)."""
    out = []
    for change in scenario.operating_points:
        moved = dataclasses.replace(scenario, plant={**scenario.plant, "eas_kts": change.eas_kts})
        target = model_for(moved).operating_point()
        out.append({"at_s": change.at_s, "ramp_s": change.ramp_s, "eas_kts": change.eas_kts, "x0": target["x0"],
                    "trim_command": target["trim_command"], "state_names": target["state_names"],
                    # the linearisation there: chapter 10's per-mode design model (fcc.law = "piecewise")
                    "A": target["A"], "B_by_input": target.get("B_by_input")})
    return out


class OperatingSchedule:
    """Where the trim is at time t (pure): the operating point's own until the first change, then a
    linear move over each change's ramp to the next trim (§11.4.2 case III: 90 kt to 100 kt)."""

    def __init__(self, op: dict):
        names = op["state_names"]
        speed = [names.index(n) for n in ("u_b_ftps", "v_b_ftps", "w_b_ftps")]
        self._points = [(0.0, 0.0, np.array(op["x0"], float), dict(op.get("trim_command", {})))]
        for c in op.get("schedule", []):
            self._points.append((float(c["at_s"]), float(c["ramp_s"]), np.array(c["x0"], float), dict(c["trim_command"])))
        self._speed = speed
        self.changes = len(self._points) - 1

    def at(self, t_s: float) -> tuple[np.ndarray, dict, float]:
        """(x0, trim command by input name, trim airspeed [ft/s]) at t_s."""
        x0, trim = self._points[0][2], self._points[0][3]
        for at_s, ramp_s, x1, trim1 in self._points[1:]:
            if t_s <= at_s:
                break
            w = min(1.0, (t_s - at_s) / ramp_s)
            x0 = (1 - w) * x0 + w * x1
            trim = {k: (1 - w) * trim.get(k, 0.0) + w * v for k, v in trim1.items()}
        return x0, trim, float(np.linalg.norm(x0[self._speed]))

    def ramp_ends(self) -> list[tuple[float, float]]:
        """(start, end) of every change's ramp [s]."""
        return [(at_s, at_s + ramp_s) for at_s, ramp_s, _x, _u in self._points[1:]]


class OperatingPointError(ValueError):
    pass


def read(path: str | Path) -> dict:
    """Load and check an operating-point file; OperatingPointError names what is wrong."""
    try:
        op = json.loads(Path(path).read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise OperatingPointError(f"cannot read operating point {path}: {exc}") from exc
    for key in ("period_s", "x0", "u0", "A", "B", "C", "input_names", "design"):
        if key not in op:
            raise OperatingPointError(f"operating point {path}: field {key!r} missing")
    n, m = len(op["x0"]), len(op["u0"])
    if np.shape(op["A"]) != (n, n) or np.shape(op["B"]) != (n, m) or np.shape(op["C"])[1:] != (n,):
        raise OperatingPointError(f"operating point {path}: A, B, C shapes do not match x0 ({n}) and u0 ({m})")
    if not all(np.isfinite(np.array(op[k], dtype=float)).all() for k in ("x0", "u0", "A", "B", "C")):
        raise OperatingPointError(f"operating point {path}: non-finite numbers")
    return op


def design_models(scenario, realistic: bool | None = None, outputs: str | None = None,
                  inputs: tuple[str, ...] | None = None) -> dict[str, tuple]:
    """(A, B, C) of the sampled model the FCC would face, nominal and each damage case, for the
    design-condition check. outputs and inputs default to the scenario's FCC configuration
    ([fcc] outputs / inputs, else y = [θ, ψ] and elevator, rudder).
    realistic (default: the scenario's actuators): the linearization seen
    through the first-order servos and the whole loop delay (command + surface + sensor), exactly
    ZOH-sampled (sampling.zoh_with_delay); the delays are moved to the input, which leaves the
    input-output map, and so the conditions, unchanged. Otherwise the rigid sampled model."""
    from plant_service import linear_gtm
    from plant_service.sampling import with_servos, zoh_with_delay

    from fcc_service.conditions import output_matrix

    model = model_for(scenario)
    op = model.operating_point()
    outputs = outputs or "; ".join(scenario.loop.outputs)
    inputs = tuple(inputs or scenario.loop.inputs or op["input_names"])
    C = output_matrix(outputs, op["state_names"]) if outputs else np.array(op["C"])
    if scenario.model == "linear" and inputs != tuple(op["input_names"]):
        raise ValueError(f"the linear model's inputs are {op['input_names']}, not {list(inputs)}")
    if realistic is None:
        realistic = scenario.model == "gtm" and not getattr(model, "ideal_actuators", True)
    out = {}
    for case in [0] + sorted(model.damage_cases):
        name = "nominal" if case == 0 else f"{case} {model.damage_cases[case]}"
        if scenario.model == "linear":
            cont = linear_gtm.continuous(case)
            A, B = cont.A, cont.B
            if not realistic:
                sampled = linear_gtm.discrete(case, scenario.period_s)
                out[name] = (sampled.A, sampled.B, C)
                continue
        else:
            lin = model.linearize(case, discrete=not realistic, inputs=inputs)
            A, B = np.array(lin["A"]), np.array(lin["B"])
            if not realistic:
                out[name] = (A, B, C)
                continue
        params = model_class("gtm")(scenario.period_s, ideal_actuators=True).gtm.params if scenario.model == "linear" \
            else model.gtm.params
        omega = 2 * np.pi * params["actuators"]["ELLOB"]["freq_Hz"]
        d = params["delays_and_filters"]
        delay_s = (d["uplink_command_delay_s"] + d["actuator_output_delay_s"] + d["downlink_sensor_delay_s"]) \
            * getattr(model, "delay_scale", 1.0)
        Aa, Ba = with_servos(A, B, omega)
        Ad, Bd = zoh_with_delay(Aa, Ba, scenario.period_s, delay_s)
        out[name] = (Ad, Bd, np.hstack([C, np.zeros((C.shape[0], Ad.shape[0] - C.shape[1]))]))
    return out
