"""MAV_CMD_INJECT_FAILURE → plant faults: the capability table (pure; the plant node answers with
the MAV_RESULT). Anything not listed is NACKed with MAV_RESULT_UNSUPPORTED, never silently ignored.

| FAILURE_UNIT (param1)        | instance (param3)                 | FAILURE_TYPE (param2) → fault                     |
|------------------------------|-----------------------------------|---------------------------------------------------|
| SYSTEM_SERVO                 | 1..16 = ELLOB ELLIB ELRIB ELROB   | OK: clear; STUCK: lock in place; WRONG: hard-over |
|                              | AILL AILR RUDU RUDL SPLLIB SPLLOB | (param4 ≥ 0 upper limit, < 0 lower); OFF: float;  |
|                              | SPLRIB SPLROB FLAPLIB FLAPLOB     | SLOW: loss of effectiveness, param4 = remaining   |
|                              | FLAPRIB FLAPROB (servos.py)       |                                                   |
| SENSOR_GYRO                  | 1..3 = p, q, r                    | OK: clear; STUCK: stuck; WRONG: bias = param4;    |
| SENSOR_AIRSPEED / BARO / MAG | any: airspeed / altitude / ψ      | GARBAGE: noise, σ = param4                        |

Any published channel (θ, φ, body velocities, …) through the project command FTC_CMD_SET_SENSOR_FAULT
(param1 channel index, then gain, bias, drift, noise, stuck; the identity clears it): `sensor_command`;
a bias times a known signal b_f sin(ω t) through FTC_CMD_SET_SENSOR_SIGNAL_BIAS (index, b_f, ω),
added to what the channel already has: `signal_bias_command`.
Wind and turbulence through FTC_CMD_SET_WIND (NED wind, σ u v w, scale length; all zero clears):
`wind_command`; a periodic gust A sin(ω t) onto it through FTC_CMD_SET_WIND_PERIODIC (NED amplitudes,
ω; zero amplitudes remove it): `periodic_wind_command`. Damage through FTC_CMD_SET_DAMAGE (param1 case, 0 clears).

`commands_for` is the inverse, for operators' tools (the campaign runner): the commands that set or
clear one fault, preferring MAV_CMD_INJECT_FAILURE wherever the table above can express it.
"""

from __future__ import annotations

import math
from dataclasses import replace

from plant_service.faults import ActuatorFault, ScheduledFault, SensorFault, Wind

SENSOR_CHANNELS = {
    "SENSOR_GYRO": ("p_radps", "q_radps", "r_radps"),
    "SENSOR_AIRSPEED": ("airspeed_ftps",),
    "SENSOR_BARO": ("altitude_ft",),
    "SENSOR_MAG": ("psi_rad",),
}


class Unsupported(ValueError):
    pass


def translate(m, unit: int, failure_type: int, instance: int, value: float,
              servo_names: tuple[str, ...]) -> ScheduledFault:
    """The fault a command asks for; Unsupported (with the reason) when the plant cannot apply it."""
    if not math.isfinite(value):
        raise Unsupported("param4 must be finite")
    if unit == m.FAILURE_UNIT_SYSTEM_SERVO:
        if not 1 <= instance <= len(servo_names):
            raise Unsupported(f"servo instance {instance}: this model has {len(servo_names)} servos")
        surface = servo_names[instance - 1]
        faults = {m.FAILURE_TYPE_OK: None,
                  m.FAILURE_TYPE_STUCK: ActuatorFault("lock"),
                  m.FAILURE_TYPE_WRONG: ActuatorFault("hard_over", 1.0 if value >= 0 else -1.0),
                  m.FAILURE_TYPE_OFF: ActuatorFault("float")}
        if failure_type == m.FAILURE_TYPE_SLOW:
            try:
                return ScheduledFault(0, "actuator", surface, ActuatorFault("loss", value))
            except ValueError as exc:
                raise Unsupported(str(exc)) from None
        if failure_type not in faults:
            raise Unsupported(f"failure type {failure_type} not supported for servos")
        return ScheduledFault(0, "actuator", surface, faults[failure_type])
    for name, channels in SENSOR_CHANNELS.items():
        if unit == getattr(m, f"FAILURE_UNIT_{name}"):
            channel = channels[instance - 1] if len(channels) > 1 and 1 <= instance <= len(channels) else \
                channels[0] if len(channels) == 1 else None
            if channel is None:
                raise Unsupported(f"{name} instance {instance}: known 1..{len(channels)}")
            sensor_faults = {m.FAILURE_TYPE_OK: None, m.FAILURE_TYPE_STUCK: SensorFault(stuck=True),
                             m.FAILURE_TYPE_WRONG: SensorFault(bias=value)}
            if failure_type == m.FAILURE_TYPE_GARBAGE:
                if value < 0:
                    raise Unsupported("noise σ (param4) must be >= 0")
                return ScheduledFault(0, "sensor", channel, SensorFault(noise_std=value))
            if failure_type not in sensor_faults:
                raise Unsupported(f"failure type {failure_type} not supported for {name}")
            return ScheduledFault(0, "sensor", channel, sensor_faults[failure_type])
    raise Unsupported(f"failure unit {unit} is not simulated by this plant")


def damage_command(params) -> ScheduledFault:
    """FTC_CMD_SET_DAMAGE → the damage case in param1 (0 clears it)."""
    case = params[0]
    if not (math.isfinite(case) and float(case).is_integer()):
        raise Unsupported(f"damage case must be a whole number, got {case}")
    return ScheduledFault(0, "damage", "damage", int(case))


def sensor_command(params, channels: tuple[str, ...]) -> ScheduledFault:
    """FTC_CMD_SET_SENSOR_FAULT → the fault (None = clear when the parameters are the identity)."""
    index, gain, bias, drift, noise, stuck = params[:6]
    if not all(math.isfinite(v) for v in params[:6]):
        raise Unsupported("parameters must be finite")
    if not (float(index).is_integer() and 0 <= index < len(channels)):
        raise Unsupported(f"channel index {index}: known 0..{len(channels) - 1}")
    if (gain, bias, drift, noise, stuck) == (1.0, 0.0, 0.0, 0.0, 0.0):
        fault = None
    else:
        try:
            fault = SensorFault(gain=gain, bias=bias, drift_per_s=drift, noise_std=noise, stuck=bool(stuck))
        except ValueError as exc:
            raise Unsupported(str(exc)) from None
    return ScheduledFault(0, "sensor", channels[int(index)], fault)


def signal_bias_command(params, channels: tuple[str, ...]) -> ScheduledFault:
    """FTC_CMD_SET_SENSOR_SIGNAL_BIAS → (b_f, ω) for the channel's uncertainty (b_f = 0 removes it)."""
    index, amplitude, frequency = params[:3]
    if not all(math.isfinite(v) for v in params[:3]):
        raise Unsupported("parameters must be finite")
    if not (float(index).is_integer() and 0 <= index < len(channels)):
        raise Unsupported(f"channel index {index}: known 0..{len(channels) - 1}")
    return ScheduledFault(0, "sensor_signal", channels[int(index)], (float(amplitude), float(frequency)))


def wind_command(params) -> ScheduledFault:
    """FTC_CMD_SET_WIND → the wind (None = clear when every parameter is 0)."""
    values = tuple(params[:7])
    if not all(math.isfinite(v) for v in values):
        raise Unsupported("parameters must be finite")
    if not any(values):
        return ScheduledFault(0, "wind", "air", None)
    north, east, down, su, sv, sw, length = values
    try:
        wind = Wind(north, east, down, su, sv, sw, length or Wind.scale_length_ft)
    except ValueError as exc:
        raise Unsupported(str(exc)) from None
    return ScheduledFault(0, "wind", "air", wind)


def periodic_wind_command(params) -> ScheduledFault:
    """FTC_CMD_SET_WIND_PERIODIC → ((north, east, down) amplitudes [ft/s], ω [rad/s]) for the wind."""
    north, east, down, freq = (float(v) for v in params[:4])
    if not all(math.isfinite(v) for v in (north, east, down, freq)):
        raise Unsupported("parameters must be finite")
    if any((north, east, down)) and not freq > 0:
        raise Unsupported(f"a periodic gust needs a frequency > 0 rad/s, got {freq}")
    return ScheduledFault(0, "wind_periodic", "air", ((north, east, down), freq))


def commands_for(m, kind: str, target: str, fault, servo_names: tuple[str, ...],
                 sensor_channels: tuple[str, ...]) -> list[tuple[int, tuple[float, ...]]]:
    """The (MAV_CMD, params) to send, in order, to make the plant set `fault` on `target` (fault
    None: clear it). Unsupported when no command can say it."""
    if kind == "sensor" and fault is not None and fault.signal_bias:
        if target not in sensor_channels:
            raise Unsupported(f"no sensor channel {target!r}; known: {list(sensor_channels)}")
        rest = replace(fault, signal_bias=0.0, signal_freq_radps=0.0)
        signal = (m.FTC_CMD_SET_SENSOR_SIGNAL_BIAS,
                  (float(sensor_channels.index(target)), fault.signal_bias, fault.signal_freq_radps))
        return ([] if rest == SensorFault() else [_command_for(m, kind, target, rest, servo_names, sensor_channels)]) \
            + [signal]
    if kind == "wind" and fault is not None and any(fault.periodic_ftps):
        rest = replace(fault, periodic_north_ftps=0.0, periodic_east_ftps=0.0, periodic_down_ftps=0.0,
                       periodic_freq_radps=0.0)
        return [_command_for(m, kind, target, rest, servo_names, sensor_channels),
                (m.FTC_CMD_SET_WIND_PERIODIC, (*fault.periodic_ftps, fault.periodic_freq_radps))]
    return [_command_for(m, kind, target, fault, servo_names, sensor_channels)]


def _command_for(m, kind: str, target: str, fault, servo_names: tuple[str, ...],
                 sensor_channels: tuple[str, ...]) -> tuple[int, tuple[float, ...]]:
    if kind == "damage":
        return m.FTC_CMD_SET_DAMAGE, (float(fault or 0),)
    if kind == "wind":
        if fault is None:
            return m.FTC_CMD_SET_WIND, (0.0,) * 7
        return m.FTC_CMD_SET_WIND, (fault.north_ftps, fault.east_ftps, fault.down_ftps, fault.sigma_u_ftps,
                                    fault.sigma_v_ftps, fault.sigma_w_ftps, fault.scale_length_ft)
    if kind == "actuator":
        if target not in servo_names:
            raise Unsupported(f"no servo {target!r}; known: {list(servo_names)}")
        instance = float(servo_names.index(target) + 1)
        unit = m.FAILURE_UNIT_SYSTEM_SERVO
        if fault is None:
            return m.MAV_CMD_INJECT_FAILURE, (unit, m.FAILURE_TYPE_OK, instance, 0.0)
        failure_type, value = {"lock": (m.FAILURE_TYPE_STUCK, 0.0), "hard_over": (m.FAILURE_TYPE_WRONG, fault.value),
                               "float": (m.FAILURE_TYPE_OFF, 0.0),
                               "loss": (m.FAILURE_TYPE_SLOW, fault.value)}[fault.mode]
        return m.MAV_CMD_INJECT_FAILURE, (unit, failure_type, instance, value)
    if kind == "sensor":
        return _sensor_command_for(m, target, fault, sensor_channels)
    raise Unsupported(f"unknown fault kind {kind!r}")


def _sensor_command_for(m, channel: str, fault, sensor_channels: tuple[str, ...]):
    for unit_name, channels in SENSOR_CHANNELS.items():
        if channel not in channels:
            continue
        unit, instance = getattr(m, f"FAILURE_UNIT_{unit_name}"), float(channels.index(channel) + 1)
        simple = {SensorFault(): (m.FAILURE_TYPE_OK, 0.0), SensorFault(stuck=True): (m.FAILURE_TYPE_STUCK, 0.0)}
        if fault is None:
            return m.MAV_CMD_INJECT_FAILURE, (unit, m.FAILURE_TYPE_OK, instance, 0.0)
        if fault in simple:
            return m.MAV_CMD_INJECT_FAILURE, (unit, simple[fault][0], instance, 0.0)
        if fault == SensorFault(bias=fault.bias):
            return m.MAV_CMD_INJECT_FAILURE, (unit, m.FAILURE_TYPE_WRONG, instance, fault.bias)
        if fault == SensorFault(noise_std=fault.noise_std):
            return m.MAV_CMD_INJECT_FAILURE, (unit, m.FAILURE_TYPE_GARBAGE, instance, fault.noise_std)
    if channel not in sensor_channels:
        raise Unsupported(f"no sensor channel {channel!r}; known: {list(sensor_channels)}")
    index = float(sensor_channels.index(channel))
    if fault is None:
        return m.FTC_CMD_SET_SENSOR_FAULT, (index, 1.0, 0.0, 0.0, 0.0, 0.0)
    return m.FTC_CMD_SET_SENSOR_FAULT, (index, fault.gain, fault.bias, fault.drift_per_s, fault.noise_std,
                                        float(fault.stuck))
