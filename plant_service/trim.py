"""The plant's trim tool: builds the plant a configuration flies, and writes the operating-point
file (ftc_aircraft.operating_point), the one hand-over from the simulation side to the flight side."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from ftc_aircraft import conditions
from ftc_aircraft.operating_point import DamageModel, DesignInfo, OperatingPoint, TrimChange
from ftc_bus.errors import ConfigError
from plant_service.config import MODELS, PlantConfig
from plant_service.linear_gtm import LinearGTM

SURFACE_LIMITS_DEG = {"elevator_deg": (-30.0, 20.0), "aileron_deg": (-20.0, 20.0), "rudder_deg": (-30.0, 30.0),
                      "throttle_frac": (0.0, 1.0)}


def model_class(name: str):
    """The plant model class of a model name. The nonlinear GTM is imported here, when asked for:
    its numba kernels cost a process about a second to load, and the services flying the linear
    model (and those that never build a plant) need not pay it."""
    if name == "gtm":
        from plant_service.gtm_plant import NonlinearGTM
        return NonlinearGTM
    return LinearGTM


def build_model(name: str, period_s: float, **options):
    """A plant model by name; `options` are the configuration's [plant] table."""
    if name not in MODELS:
        raise ConfigError(f"unknown plant model {name!r}; known: {sorted(MODELS)}")
    try:
        return model_class(name)(period_s, **options)
    except TypeError as exc:
        raise ConfigError(f"plant options for model {name!r}: {exc}") from None


def model_for(config: PlantConfig):
    """The plant model a configuration flies."""
    options = dict(config.options)
    if config.model == "gtm":
        options["seed"] = config.seed
    return build_model(config.model, config.period_s, **options)


def sensor_channels(config: PlantConfig) -> tuple[str, ...]:
    """The fault targets among the sensors, in the order FTC_CMD_SET_SENSOR_FAULT indexes them:
    the published channels, then each redundant copy "channel#i"."""
    from ftc_bus.messages import PlantState

    channels = PlantState.channels()
    return channels + tuple(f"{c}#{i}" for c, w in config.redundant_sensors.items() for i in range(1, len(w) + 1))


def plant_core_for(config: PlantConfig, model=None):
    """The plant core a configuration flies (its model, schedule, sensors and noise)."""
    from plant_service.core import PlantCore

    model = model or model_for(config)
    return PlantCore(model, fault_manager_for(config, model), seed=config.seed,
                     redundant_sensors=config.redundant_sensors, sensor_noise=config.sensor_noise)


def fault_manager_for(config: PlantConfig, model):
    """The plant's fault manager with the configuration's schedule (onsets and clears)."""
    from plant_service.faults import FaultManager, ScheduledFault

    usec = lambda s: int(round(s * 1e6))  # noqa: E731
    schedule = []
    for d in config.damage:
        schedule.append(ScheduledFault(usec(d.at_s), "damage", "damage", d.case))
        if d.clear_s is not None:
            schedule.append(ScheduledFault(usec(d.clear_s), "damage", "damage", 0))
    for e in config.faults:
        schedule.append(ScheduledFault(usec(e.at_s), e.kind, e.target, e.fault))
        if e.clear_s is not None:
            schedule.append(ScheduledFault(usec(e.clear_s), e.kind, e.target, None))
    return FaultManager(model.damage_cases, schedule, getattr(model, "actuator_names", ()), sensor_channels(config),
                        supports_wind=getattr(model, "supports_wind", False))


def operating_point(model, changes: tuple[TrimChange, ...] = ()) -> OperatingPoint:
    """The model's operating point with its design information (§7.1 (A3)-(A4)), its nominal
    servos (None for a model without) and the scheduled changes."""
    raw = model.operating_point()
    A, B, C = (np.array(raw[k]) for k in ("A", "B", "C"))
    kp = conditions.high_frequency_gain(A, B, C)
    design = DesignInfo("diag{z + a_i}", tuple(conditions.relative_degrees(A, B, C)),
                        tuple(conditions.leading_minor_signs(kp)), dict(SURFACE_LIMITS_DEG))
    op = OperatingPoint.from_dict({**raw, "design": vars(design)})
    return dataclasses.replace(op, servos=getattr(model, "servo_description", None), schedule=tuple(changes))


def write(model, path: str | Path, config: PlantConfig | None = None) -> OperatingPoint:
    """Write the operating point of the model, with the configuration's scheduled operating-point
    changes (the trim each one moves to) when it has any."""
    op = operating_point(model, schedule(config) if config is not None else ())
    op.write(path)
    return op


def schedule(config: PlantConfig) -> tuple[TrimChange, ...]:
    """Each [[operating_points]] change with the trim it moves to (x0, trim command) and the
    sampled linearisation there (A, B_by_input, f0: chapter 10's per-mode design model) and its damage models."""
    out = []
    for change in config.operating_points:
        moved = dataclasses.replace(config, options={**config.options, "eas_kts": change.eas_kts})
        target = model_for(moved).operating_point()
        by_input = target.get("B_by_input")
        out.append(TrimChange(change.at_s, change.ramp_s, change.eas_kts, np.array(target["x0"], dtype=float),
                              dict(target["trim_command"]), np.array(target["A"], dtype=float),
                              None if by_input is None else {k: np.array(v, dtype=float) for k, v in by_input.items()},
                              None if target.get("f0") is None else np.array(target["f0"], dtype=float),
                              tuple(DamageModel.from_dict(d) for d in target.get("damage_models", ()))))
    return tuple(out)


def design_models(config: PlantConfig, realistic: bool | None = None, outputs: str | None = None,
                  inputs: tuple[str, ...] | None = None) -> dict[str, tuple]:
    """(A, B, C) of the sampled model the FCC would face, nominal and each damage case, for the
    design-condition check. outputs ("theta_rad + 0.5*q_radps; psi_rad", as the FCC's [fcc] outputs)
    and inputs default to the operating point's: y = [θ, ψ] and elevator, rudder.
    realistic (default: the configuration's actuators): the linearization seen
    through the first-order servos and the whole loop delay (command + surface + sensor), exactly
    ZOH-sampled (sampling.zoh_with_delay); the delays are moved to the input, which leaves the
    input-output map, and so the conditions, unchanged. Otherwise the rigid sampled model."""
    from plant_service import linear_gtm
    from plant_service.sampling import with_servos, zoh_with_delay

    model = model_for(config)
    op = model.operating_point()
    inputs = tuple(inputs or op["input_names"])
    C = conditions.output_matrix(outputs, op["state_names"]) if outputs else np.array(op["C"])
    if config.model == "linear" and inputs != tuple(op["input_names"]):
        raise ConfigError(f"the linear model's inputs are {op['input_names']}, not {list(inputs)}")
    if realistic is None:
        realistic = config.model == "gtm" and not getattr(model, "ideal_actuators", True)
    out = {}
    for case in [0] + sorted(model.damage_cases):
        name = "nominal" if case == 0 else f"{case} {model.damage_cases[case]}"
        if config.model == "linear":
            cont = linear_gtm.continuous(case)
            A, B = cont.A, cont.B
            if not realistic:
                sampled = linear_gtm.discrete(case, config.period_s)
                out[name] = (sampled.A, sampled.B, C)
                continue
        else:
            lin = model.linearize(case, discrete=not realistic, inputs=inputs)
            A, B = np.array(lin["A"]), np.array(lin["B"])
            if not realistic:
                out[name] = (A, B, C)
                continue
        params = model_class("gtm")(config.period_s, ideal_actuators=True).gtm.params if config.model == "linear" \
            else model.gtm.params
        omega = 2 * np.pi * params["actuators"]["ELLOB"]["freq_Hz"]
        d = params["delays_and_filters"]
        delay_s = (d["uplink_command_delay_s"] + d["actuator_output_delay_s"] + d["downlink_sensor_delay_s"]) \
            * getattr(model, "delay_scale", 1.0)
        Aa, Ba = with_servos(A, B, omega)
        Ad, Bd = zoh_with_delay(Aa, Ba, config.period_s, delay_s)
        out[name] = (Ad, Bd, np.hstack([C, np.zeros((C.shape[0], Ad.shape[0] - C.shape[1]))]))
    return out
