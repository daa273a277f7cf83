"""The one table of which MAVLink message carries which signal, in which unit and scaling.

Every service converts between its own physical quantities and MAVLink only through this module.
Units inside the stack are the GTM's imperial ones (ft, ft/s, rad, rad/s, surface deflections in
deg); units on the wire are MAVLink's (SI, or as the message definition says).

| topic (see keys.py)  | message(s)                           | signal -> field, wire unit, scaling                    |
|----------------------|--------------------------------------|--------------------------------------------------------|
| plant/state          | ODOMETRY (frame LOCAL_NED, child     | u_b, v_b, w_b [ft/s] -> vx, vy, vz [m/s] x 0.3048;     |
|                      | BODY_FRD)                            | p, q, r [rad/s] -> rollspeed, pitchspeed, yawspeed;    |
|                      |                                      | phi, theta, psi [rad] -> q (w, x, y, z), ZYX Euler;    |
|                      |                                      | north, east, down [ft] -> x, y, z [m] x 0.3048         |
|                      | HIL_STATE_QUATERNION                 | airspeed [ft/s] -> true_airspeed [cm/s] x 30.48;       |
|                      |                                      | NED velocity -> vx, vy, vz [cm/s]; altitude -> alt [mm]|
|                      | AOA_SSA (ArduPilot's, in ftc.xml)    | alpha, beta [rad] -> AOA, SSA [deg] (air-data vanes)   |
|                      | SIM_STATE (when the plant sends      | the simulator's truth, before sensor faults and noise: |
|                      | truth)                               | phi, theta, psi [rad] -> roll, pitch, yaw; p, q, r     |
|                      |                                      | [rad/s] -> xgyro, ygyro, zgyro (for metrics only)      |
|                      | ACTUATOR_OUTPUT_STATUS               | surfaces held over [(k-1)T, kT) (position sensors):    |
|                      |                                      | actuator[0..3] = elevator, aileron, rudder [deg],      |
|                      |                                      | throttle [0..1]; actuator[4..11] = each servo of      |
|                      |                                      | MONITORED_SERVOS [deg] when the model has servos      |
|                      |                                      | (active bits 4..11 set), 15 ms old like the rest       |
| fcc/actuators        | HIL_ACTUATOR_CONTROLS                | elevator [deg] -> controls[0] / 30; aileron [deg] ->   |
|                      |                                      | controls[1] / 20; rudder [deg] -> controls[2] / 30;    |
|                      |                                      | throttle [0..1] -> controls[3]; |control| <= 1         |
| fcc/status           | DEBUG_FLOAT_ARRAY name FCC_STAT      | FCC_STATUS_FIELDS, SI / rad                            |
| detector/residuals   | DEBUG_FLOAT_ARRAY name DET_RESID     | DETECTOR_FIELDS                                        |
| detector/alerts      | STATUSTEXT + FTC_ALERT               | Alert fields (humans + machines)                       |
| <svc>/progress       | FTC_SAMPLE_ACK                       | lockstep credit                                        |
| plant/run            | FTC_RUN_STATUS                       | run clock                                              |
| <svc>/heartbeat      | HEARTBEAT                            | liveness, MAV_STATE                                    |
| cmd/<target>(/ack)   | COMMAND_LONG / COMMAND_ACK           | fault injection and project commands                   |

Time on every per-sample message: time_usec = k * T_usec, the sample index k times the period.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ftc_bus import signing

FT_TO_M = 0.3048

# MAVLink component ids of the services (system id = vehicle id; the ground station is 255).
COMP_FCC = 1              # MAV_COMP_ID_AUTOPILOT1
COMP_PLANT = 25           # MAV_COMP_ID_USER1
COMP_DETECTOR = 26        # MAV_COMP_ID_USER2
COMP_GROUND_STATION = 190  # MAV_COMP_ID_MISSIONPLANNER
GROUND_STATION_SYSTEM_ID = 255
SERVICE_COMPONENTS = {"plant": COMP_PLANT, "fcc": COMP_FCC, "detector": COMP_DETECTOR,
                      "ground_station": COMP_GROUND_STATION}

# Dissertation state order (§4.4.1): x = [u_b, w_b, q_b, theta, v_b, r_b, p_b, phi, psi].
STATE_ORDER = ("u_b_ftps", "w_b_ftps", "q_radps", "theta_rad",
               "v_b_ftps", "r_radps", "p_radps", "phi_rad", "psi_rad")

# HIL_ACTUATOR_CONTROLS channel -> (surface, full-scale value in the surface's unit).
ACTUATOR_CHANNELS = {
    "elevator_deg": (0, 30.0),
    "aileron_deg": (1, 20.0),
    "rudder_deg": (2, 30.0),
    "throttle_frac": (3, 1.0),
}

# The servoed surfaces whose own position sensors the plant reports (ACTUATOR_OUTPUT_STATUS
# actuator[4..11]); an alert's component for an actuator fault is 1 + the index here.
MONITORED_SERVOS = ("ELLOB", "ELLIB", "ELRIB", "ELROB", "AILL", "AILR", "RUDU", "RUDL")
_SERVO_SLOT = 4
_GROUPED_ACTIVE = 0b1111
_SERVOS_ACTIVE = ((1 << len(MONITORED_SERVOS)) - 1) << _SERVO_SLOT

# Reference origin of the flat-earth position (NASA Wallops flight facility), for lat/lon only.
ORIGIN_LAT_DEG = 37.9402
ORIGIN_LON_DEG = -75.4664
_M_PER_DEG_LAT = 111_320.0


class DecodeError(ValueError):
    """A well-formed MAVLink payload that does not carry what the topic requires."""

    def __init__(self, kind: str, detail: str):
        super().__init__(f"{kind}: {detail}")
        self.kind = kind
        self.detail = detail


def _by_type(msgs) -> dict:
    return {m.get_type(): m for m in msgs}


# ---------------------------------------------------------------------------------------------
# Plant state
# ---------------------------------------------------------------------------------------------
TRUTH_FIELDS = ("phi_rad", "theta_rad", "psi_rad", "p_radps", "q_radps", "r_radps")


@dataclass(frozen=True)
class PlantState:
    """What the aircraft's sensors report at one sample (absolute values, not perturbations)."""

    time_usec: int
    u_b_ftps: float
    v_b_ftps: float
    w_b_ftps: float
    p_radps: float
    q_radps: float
    r_radps: float
    phi_rad: float
    theta_rad: float
    psi_rad: float
    north_ft: float = 0.0
    east_ft: float = 0.0
    down_ft: float = 0.0
    airspeed_ftps: float = 0.0
    altitude_ft: float = 0.0
    # air data: the vanes' angle of attack and sideslip [rad] (with airspeed_ftps, the air-relative velocity)
    alpha_rad: float = 0.0
    beta_rad: float = 0.0
    # surface positions measured over the sample interval that ended at time_usec (trim at k = 0)
    elevator_deg: float = 0.0
    aileron_deg: float = 0.0
    rudder_deg: float = 0.0
    throttle_frac: float = 0.0
    # each servo's own position sensor [deg], MONITORED_SERVOS order; () for a model without servos
    servo_deg: tuple[float, ...] = ()
    # the simulator's true (phi, theta, psi) [rad] and (p, q, r) [rad/s], TRUTH_FIELDS order, untouched
    # by sensor faults; () when not sent. No service controls on it: campaigns score with it
    truth: tuple[float, ...] = ()

    @staticmethod
    def channels() -> tuple[str, ...]:
        """The scalar sensor channels, in field order (what sensor faults and noise address)."""
        return tuple(f for f in PlantState.__dataclass_fields__ if f not in ("time_usec", "servo_deg", "truth"))

    def truth_values(self) -> dict:
        """{"true_theta_rad": …, …} (empty when the plant sent no truth)."""
        return {f"true_{name}": value for name, value in zip(TRUTH_FIELDS, self.truth)}

    def vector(self) -> np.ndarray:
        """The state in the dissertation's order STATE_ORDER (ft/s, rad/s, rad)."""
        return np.array([getattr(self, name) for name in STATE_ORDER])

    @staticmethod
    def from_vector(time_usec: int, x, **extra) -> "PlantState":
        state: dict = dict(zip(STATE_ORDER, map(float, x)))
        return PlantState(time_usec=time_usec, **state, **extra)


# The attitude and position conversions below are the state bundle's own compiled ones
# (ftc_bus.state_bundle), so that the bundle and everything else convert alike, to the bit.

def euler_to_quaternion(phi: float, theta: float, psi: float) -> tuple[float, float, float, float]:
    """ZYX (yaw, pitch, roll) Euler angles [rad] -> unit quaternion (w, x, y, z), MAVLink order."""
    from ftc_bus import state_bundle

    return state_bundle.euler_to_quaternion(float(phi), float(theta), float(psi))


def quaternion_to_euler(q) -> tuple[float, float, float]:
    """Unit quaternion (w, x, y, z) -> ZYX Euler angles (phi, theta, psi) [rad] (normalised first);
    DecodeError for a zero-length one."""
    from ftc_bus import state_bundle

    w, x, y, z = (float(c) for c in q)
    if not math.sqrt(w * w + x * x + y * y + z * z) > 0.0:
        raise DecodeError("bad_quaternion", "zero-length attitude quaternion")
    return state_bundle.quaternion_to_euler(w, x, y, z)


def lat_lon_deg(north_ft: float, east_ft: float) -> tuple[float, float]:
    """Latitude and longitude [deg] of a north/east offset from the flight's origin (flat earth)."""
    from ftc_bus import state_bundle

    return state_bundle.lat_lon_deg(float(north_ft), float(east_ft))


def body_to_ned(phi: float, theta: float, psi: float, vector_body) -> np.ndarray:
    """Rotate a body-axis vector into north-east-down with ZYX Euler angles [rad]."""
    from ftc_bus import state_bundle

    return np.array(state_bundle.body_to_ned(float(phi), float(theta), float(psi), *map(float, vector_body)))


def encode_state(codec, state: PlantState) -> bytes:
    """The plant/state payload: ODOMETRY, HIL_STATE_QUATERNION, ACTUATOR_OUTPUT_STATUS, AOA_SSA and,
    with the truth, SIM_STATE, as the table above maps them, packed in one compiled call
    (ftc_bus.state_bundle.encode). ValueError for a state the wire cannot carry."""
    from ftc_bus import state_bundle

    return state_bundle.encode(codec, state)


# the messages every plant/state payload carries (SIM_STATE, the truth, is optional)
STATE_MESSAGES = ("ODOMETRY", "HIL_STATE_QUATERNION", "ACTUATOR_OUTPUT_STATUS", "AOA_SSA")


def decode_state(msgs) -> PlantState:
    """PlantState from the messages of one plant/state payload; DecodeError if incomplete."""
    by_type = _by_type(msgs)
    odo, hil, servo, air = (by_type.get(t) for t in STATE_MESSAGES)
    if odo is None or hil is None or servo is None or air is None:
        raise DecodeError("incomplete_state", f"need {', '.join(STATE_MESSAGES)}, got {sorted(by_type)}")
    if not odo.time_usec == hil.time_usec == servo.time_usec == air.time_usec:
        raise DecodeError("inconsistent_state",
                          f"time_usec {odo.time_usec}, {hil.time_usec}, {servo.time_usec}, {air.time_usec}")
    phi, theta, psi = quaternion_to_euler(odo.q)
    servo_deg: tuple[float, ...] = ()
    if servo.active & _SERVOS_ACTIVE == _SERVOS_ACTIVE:
        servo_deg = tuple(float(v) for v in servo.actuator[_SERVO_SLOT:_SERVO_SLOT + len(MONITORED_SERVOS)])
    m_to_ft = 1.0 / FT_TO_M
    sim = by_type.get("SIM_STATE")
    truth = () if sim is None else (sim.roll, sim.pitch, sim.yaw, sim.xgyro, sim.ygyro, sim.zgyro)
    return PlantState(
        time_usec=odo.time_usec,
        u_b_ftps=odo.vx * m_to_ft, v_b_ftps=odo.vy * m_to_ft, w_b_ftps=odo.vz * m_to_ft,
        p_radps=odo.rollspeed, q_radps=odo.pitchspeed, r_radps=odo.yawspeed,
        phi_rad=phi, theta_rad=theta, psi_rad=psi,
        north_ft=odo.x * m_to_ft, east_ft=odo.y * m_to_ft, down_ft=odo.z * m_to_ft,
        airspeed_ftps=hil.true_airspeed / 100.0 * m_to_ft, altitude_ft=hil.alt / 1000.0 * m_to_ft,
        alpha_rad=math.radians(air.AOA), beta_rad=math.radians(air.SSA),
        elevator_deg=servo.actuator[0], aileron_deg=servo.actuator[1], rudder_deg=servo.actuator[2],
        throttle_frac=servo.actuator[3], servo_deg=servo_deg, truth=truth)


def decode_state_payload(codec, payload: bytes) -> PlantState:
    """decode_state(codec.decode(payload)) of a plant/state payload: the same PlantState and the
    same DecodeError. A bundle exactly as the plant sends it is read in one compiled call
    (ftc_bus.state_bundle.decode, no message objects); any other payload takes decode() and its
    counted rejections. The path of every consumer, every sample."""
    from ftc_bus import state_bundle

    state = state_bundle.decode(codec, payload)
    return decode_state(codec.decode(payload)) if state is None else state


# ---------------------------------------------------------------------------------------------
# Actuator commands
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class ActuatorCommand:
    """Surface and throttle commands answering sample time_usec (held until the next one)."""

    time_usec: int
    elevator_deg: float = 0.0
    aileron_deg: float = 0.0
    rudder_deg: float = 0.0
    throttle_frac: float = 0.0


def encode_actuators(codec, cmd: ActuatorCommand, lockstep: bool) -> bytes:
    """Out-of-scale commands are clipped to the full scale here (the FCC counts saturation)."""
    controls = [0.0] * 16
    for name, (channel, full_scale) in ACTUATOR_CHANNELS.items():
        controls[channel] = max(-1.0, min(1.0, getattr(cmd, name) / full_scale))
    m = codec.messages
    return codec.frame(m.MAVLink_hil_actuator_controls_message, time_usec=cmd.time_usec, controls=controls,
                       mode=m.MAV_MODE_FLAG_HIL_ENABLED, flags=1 if lockstep else 0)


def decode_actuators(msgs) -> ActuatorCommand:
    hil = _by_type(msgs).get("HIL_ACTUATOR_CONTROLS")
    if hil is None:
        raise DecodeError("unexpected_message", f"no HIL_ACTUATOR_CONTROLS in {[x.get_type() for x in msgs]}")
    values = {}
    for name, (channel, full_scale) in ACTUATOR_CHANNELS.items():
        c = hil.controls[channel]
        if not -1.0 <= c <= 1.0:
            raise DecodeError("out_of_range", f"controls[{channel}] = {c} outside [-1, 1]")
        values[name] = c * full_scale
    return ActuatorCommand(time_usec=hil.time_usec, **values)


# ---------------------------------------------------------------------------------------------
# Named float arrays (FCC status, detector residuals)
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class FloatArrayLayout:
    """A DEBUG_FLOAT_ARRAY whose elements have names (units in the names)."""

    name: str
    array_id: int
    fields: tuple[str, ...]

    def encode(self, codec, time_usec: int, values: dict) -> bytes:
        data = [float(values.get(f, 0.0)) for f in self.fields]
        data += [0.0] * (58 - len(data))
        return codec.frame(codec.messages.MAVLink_debug_float_array_message, time_usec=time_usec,
                           name=self.name.encode(), array_id=self.array_id, data=data)

    def decode(self, msgs) -> tuple[int, dict]:
        for msg in msgs:
            if msg.get_type() == "DEBUG_FLOAT_ARRAY" and msg.array_id == self.array_id:
                return msg.time_usec, dict(zip(self.fields, msg.data))
        raise DecodeError("unexpected_message", f"no DEBUG_FLOAT_ARRAY {self.name}")


# channel i = the FCC's output i (1: pitch θ-like, 2: yaw ψ-like, 3: roll φ-like when configured)
FCC_STATUS = FloatArrayLayout("FCC_STAT", 1, (
    "r1_rad", "r2_rad", "ym1_rad", "ym2_rad", "y1_rad", "y2_rad", "e1_rad", "e2_rad",
    "theta_norm", "psi_norm", "theta2_norm", "m2", "epsilon_norm",
    "elevator_deg", "rudder_deg", "saturated_samples",
    "r3_rad", "ym3_rad", "y3_rad", "e3_rad", "aileron_deg", "throttle_frac", "epsilon_over_m",
    "channels", "adapting", "bank_from_heading_rad"))

DETECTOR_RESIDUALS = FloatArrayLayout("DET_RESID", 2, (
    "healthy_residual_norm", "damaged_residual_norm", "healthy_statistic", "damaged_statistic",
    "healthy_threshold", "damaged_threshold", "healthy_residual_phi_deg", "damaged_residual_phi_deg",
    "decision"))


IDENTIFIED_MODEL_NAME = "DET_MODEL"
IDENTIFIED_MODEL_ARRAY_ID = 100        # + the state's row index


def encode_identified_model(codec, time_usec: int, A, B, f0) -> bytes:
    """The fully coupled detector's (Â(2), B̂(2), f̂0(2)) (Prop. 11.3.3; sampled, on the high-passed Δx, Δu of
    the detector's inputs, so f̂0 ≈ 0): one DEBUG_FLOAT_ARRAY per state row i (array_id 100 + i) holding
    [Â row i, B̂ row i, f̂0 i], all rows in one payload."""
    A, B, f0 = np.asarray(A, dtype=float), np.asarray(B, dtype=float), np.asarray(f0, dtype=float)
    rows = np.column_stack([A, B, f0])
    if rows.shape[1] > 58:
        raise ValueError(f"a model row of {rows.shape[1]} numbers does not fit one DEBUG_FLOAT_ARRAY (58)")
    m = codec.messages
    return codec.encode(*(m.MAVLink_debug_float_array_message(
        time_usec, IDENTIFIED_MODEL_NAME.encode(), IDENTIFIED_MODEL_ARRAY_ID + i,
        row.tolist() + [0.0] * (58 - len(row))) for i, row in enumerate(rows)))


def decode_identified_model(msgs, n_states: int, n_inputs: int) -> tuple[int, np.ndarray, np.ndarray, np.ndarray]:
    """(time_usec, Â, B̂, f̂0) from the payload of encode_identified_model; DecodeError if a row is missing."""
    rows = {msg.array_id - IDENTIFIED_MODEL_ARRAY_ID: (msg.time_usec, msg.data) for msg in msgs
            if msg.get_type() == "DEBUG_FLOAT_ARRAY" and 0 <= msg.array_id - IDENTIFIED_MODEL_ARRAY_ID < n_states}
    if len(rows) != n_states:
        raise DecodeError("bad_model", f"identified model with rows {sorted(rows)} of {n_states}")
    data = np.array([rows[i][1][:n_states + n_inputs + 1] for i in range(n_states)])
    return rows[0][0], data[:, :n_states], data[:, n_states:n_states + n_inputs], data[:, -1]


# ---------------------------------------------------------------------------------------------
# Alerts
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Alert:
    time_usec: int
    onset_usec: int
    alert_id: int
    severity: int       # MAV_SEVERITY_*
    kind: int           # FTC_FAULT_KIND_*
    state: int          # FTC_ALERT_STATE_*
    source: str
    text: str
    component: int = 0
    statistic: float = 0.0
    threshold: float = 0.0
    pattern: int = 0            # FTC_FAULT_PATTERN_*
    confidence: float = 0.0     # 0..1, see the dialect


def encode_alert(codec, alert: Alert) -> bytes:
    m = codec.messages
    return codec.encode(
        m.MAVLink_statustext_message(alert.severity, alert.text[:50].encode(), alert.alert_id & 0xFFFF, 0),
        m.MAVLink_ftc_alert_message(alert.time_usec, alert.onset_usec, alert.alert_id, alert.statistic,
                                    alert.threshold, alert.severity, alert.kind, alert.state,
                                    alert.component, alert.source[:24].encode(), alert.pattern, alert.confidence))


def decode_alert(msgs) -> Alert:
    by_type = _by_type(msgs)
    a = by_type.get("FTC_ALERT")
    if a is None:
        raise DecodeError("unexpected_message", "no FTC_ALERT")
    text = by_type["STATUSTEXT"].text if "STATUSTEXT" in by_type else ""
    return Alert(time_usec=a.time_usec, onset_usec=a.onset_usec, alert_id=a.alert_id, severity=a.severity,
                 kind=a.kind, state=a.state, source=char_field(a.source), text=char_field(text), component=a.component,
                 statistic=a.statistic, threshold=a.threshold, pattern=a.pattern, confidence=a.confidence)


def char_field(value) -> str:
    """A MAVLink char[] field as str (pymavlink gives bytes or str), up to the first NUL."""
    if isinstance(value, bytes):
        value = value.decode("utf-8", "replace")
    return value.split("\x00", 1)[0]


# ---------------------------------------------------------------------------------------------
# Lockstep bookkeeping, run clock, liveness, commands
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class SampleAck:
    time_usec: int
    samples_received: int
    samples_missed: int


def encode_sample_ack(codec, ack: SampleAck) -> bytes:
    return codec.encode(codec.messages.MAVLink_ftc_sample_ack_message(
        ack.time_usec, ack.samples_received, ack.samples_missed))


def decode_sample_ack(msgs) -> SampleAck:
    a = _by_type(msgs).get("FTC_SAMPLE_ACK")
    if a is None:
        raise DecodeError("unexpected_message", "no FTC_SAMPLE_ACK")
    return SampleAck(a.time_usec, a.samples_received, a.samples_missed)


@dataclass(frozen=True)
class RunStatus:
    time_usec: int
    period_usec: int
    samples_total: int
    late_answers: int
    state: int          # FTC_RUN_STATE_*
    clock_mode: int     # FTC_CLOCK_MODE_*


def encode_run_status(codec, status: RunStatus) -> bytes:
    return codec.encode(codec.messages.MAVLink_ftc_run_status_message(
        status.time_usec, status.period_usec, status.samples_total, status.late_answers,
        status.state, status.clock_mode))


def decode_run_status(msgs) -> RunStatus:
    r = _by_type(msgs).get("FTC_RUN_STATUS")
    if r is None:
        raise DecodeError("unexpected_message", "no FTC_RUN_STATUS")
    return RunStatus(r.time_usec, r.period_usec, r.samples_total, r.late_answers, r.state, r.clock_mode)


def encode_heartbeat(codec, mav_state: int) -> bytes:
    m = codec.messages
    return codec.encode(m.MAVLink_heartbeat_message(
        m.MAV_TYPE_FIXED_WING, m.MAV_AUTOPILOT_GENERIC, 0, 0, mav_state, 3))


@dataclass(frozen=True)
class Command:
    command: int
    params: tuple = field(default=(0.0,) * 7)
    target_component: int = 0


def encode_command(codec, target_system: int, cmd: Command) -> bytes:
    p = list(cmd.params) + [0.0] * (7 - len(cmd.params))
    return codec.encode(codec.messages.MAVLink_command_long_message(
        target_system, cmd.target_component, cmd.command, 0, *p[:7]))


def decode_command(msgs) -> Command:
    c = _by_type(msgs).get("COMMAND_LONG")
    if c is None:
        raise DecodeError("unexpected_message", "no COMMAND_LONG")
    return Command(c.command, (c.param1, c.param2, c.param3, c.param4, c.param5, c.param6, c.param7),
                   c.target_component)


def encode_command_ack(codec, command: int, result: int, target_system: int) -> bytes:
    return codec.encode(codec.messages.MAVLink_command_ack_message(command, result, 0, 0, target_system, 0))


def component_name(kind: str, component: int, servos: tuple[str, ...] = MONITORED_SERVOS,
                   sensors: tuple[str, ...] | None = None) -> str:
    """FTC_ALERT.component as a name, by the fault kind's name (dialect FTC_FAULT_KIND without its
    prefix): a servo instance (1-based, as MAV_CMD_INJECT_FAILURE) for ACTUATOR, a sensor channel
    (default PlantState.channels()) for SENSOR, a control channel ("rudder") for DAMAGE within one
    surface, a service (its MAVLink component id) for PARTICIPANT_LOST, the rejection for SECURITY;
    "" for 0, the whole aircraft."""
    if component <= 0:
        return ""
    if kind == "PARTICIPANT_LOST":
        return {c: n for n, c in SERVICE_COMPONENTS.items()}.get(component, str(component))
    if kind == "SECURITY":
        rejections = signing.REJECTION_KINDS
        return rejections[component - 1] if component <= len(rejections) else str(component)
    names: tuple[str, ...] = {"ACTUATOR": servos, "SENSOR": PlantState.channels() if sensors is None else sensors,
             "DAMAGE": tuple(n.split("_")[0] for n in ACTUATOR_CHANNELS)}.get(kind, ())
    return names[component - 1] if component <= len(names) else str(component)
