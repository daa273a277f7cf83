"""Scenario files (TOML): what to fly, for how long, with which faults, reference and tunables.

One file is read by every service; each takes its own table. Errors name the offending field.

    [scenario]   name, vehicle_id, model ("linear"), period_s, duration_s, clock ("lockstep" | "realtime")
    [[faults]]   kind = "damage", case (model specific), at_s
    [reference]  per output channel <ch> (theta, psi), all optional, summed:
                 <ch> = [[amplitude_rad, frequency_radps, phase_rad], ...]   sinusoids (a sum for richness)
                 <ch>_offset_rad = constant
                 <ch>_steps = [[amplitude_rad, at_s], ...]
                 <ch>_doublets = [[amplitude_rad, start_s, width_s], ...]   +A for width_s, then −A for width_s
    [fcc]        MracConfig fields (fcc_service.mrac; adapt = false flies the fixed-gain baseline)
                 and LoopConfig fields (fcc_service.controller): inputs = ["elevator_deg", ...],
                 outputs = ["theta_rad + 0.3*q_radps", ...] (output i tracks reference channel i
                 of theta, psi, phi), adapt_delay_gains, reference_unit_dc_gain, autothrottle_kp_per_ftps,
                 autothrottle_ki_per_ft, reengage_fade_s (τ of the fade back to the reference after a
                 gap, default 1 s; 0 steps back), heading_to_bank_kp, heading_to_bank_ki_per_s (the
                 heading loop through the bank reference), adaptation_weights = {w_b_ftps = 0.1, ...}
                 (Γζ per state, in (0, 1]), law = "discrete" (chapter 7) | "continuous" (chapters 3-5) |
                 "sensor" (ch. 6) | "piecewise" (ch. 10) | "disturbance" (ch. 9) | "inverse" (ch. 8)
    [fcc.continuous]  ContinuousMracConfig fields (fcc_service.ct_mrac), for law = "continuous"
    [fcc.disturbance] the same fields for law = "disturbance" (chapter 9; defaults ct_mrac.DISTURBANCE_REJECTION)
    [fcc.sensor]      SensorMracConfig fields (fcc_service.sensor_mrac), for law = "sensor"
    [fcc.piecewise]   PiecewiseConfig fields (fcc_service.piecewise_mrac), for law = "piecewise"
    [fcc.inverse]     InverseMracConfig fields (fcc_service.inverse_mrac), for law = "inverse"
    [detector]   DetectorConfig fields except period_s (detector_service.core); calibration =
                 "<name>" takes the measured scales and thresholds of ftc_stack/calibrations/<name>.toml
                 (`gtm_90kt`, `gtm_100kt`) under the table's own fields
    [lockstep]   participants (services the plant waits for), credit_window_samples, timeout_s,
                 safe_hold_max_s (how long the plant flies at trim without an FCC before it ends
                 the run; 0: no safe hold, the run aborts at the time-out)
    [sensors]    redundant = {theta_rad = [0.5, 0.3, 0.2]}: redundant sensors "theta_rad#1".. with a
                 weighted vote (each copy a fault target of its own);
                 noise_std = {theta_rad = 1e-4, ...}: white measurement noise on published channels
                 (in the channel's unit, seeded by scenario.seed), always on
    [plant]      model options: for "gtm" parameter_set ("v1308" | "2009"), eas_kts, altitude_ft,
                 gamma_deg (the trim point), integration_step_s (a divisor of period_s),
                 ideal_actuators (default false: 5 Hz servos, rate/position limits, delays),
                 delay_scale (default 1: multiplies the 5/10/15 ms loop delays), dead_zone_deg =
                 {ELLOB = 0.5, RUDU = [-0.2, 0.4], ...} (a dead-zone between servo and surface about
                 trim, plant_service.gtm_plant), backlash_deg = {...} (a backlash there, same form),
                 sja = {RUDU = [θ1, θ2], ...} (chapter 8's synthetic-jet
                 actuator in place of the surface: the command about trim is its input v)
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from dataclasses import dataclass
from pathlib import Path


from detector_service.config import DetectorNodeConfig
from detector_service.core import DetectorConfig
from fcc_service.config import REFERENCE_CHANNELS, FccNodeConfig, Reference
from fcc_service.controller import LAWS, LoopConfig
from fcc_service.ct_mrac import DISTURBANCE_REJECTION, ContinuousMracConfig
from fcc_service.mrac import MracConfig
from fcc_service.inverse_mrac import InverseMracConfig
from fcc_service.piecewise_mrac import PiecewiseConfig
from fcc_service.sensor_mrac import SensorMracConfig
from ftc_bus.lockstep import CLOCKS, KNOWN_PARTICIPANTS, LOCKSTEP_PARTICIPANTS, LockstepConfig, RunConfig
from plant_service.config import (MODELS, DamageEvent, FaultEvent, OperatingPointChange, PlantConfig,
                                  PlantNodeConfig)

# [plant] options per model: name -> type (the nonlinear GTM's trim point and integration)
PLANT_OPTIONS = {"linear": {},
                 "gtm": {"parameter_set": str, "eas_kts": float, "altitude_ft": float, "gamma_deg": float,
                         "integration_step_s": float, "ideal_actuators": bool, "delay_scale": float,
                         "dead_zone_deg": dict, "backlash_deg": dict, "sja": dict}}


class ScenarioError(ValueError):
    pass


@dataclass(frozen=True)
class Scenario:
    name: str
    vehicle_id: int
    model: str
    period_s: float
    duration_s: float
    clock: str
    damage: tuple[DamageEvent, ...]
    reference: Reference
    fcc: MracConfig
    detector: DetectorConfig
    lockstep: LockstepConfig
    plant: dict = dataclasses.field(default_factory=dict)
    faults: tuple = ()                    # FaultEvent: actuator and sensor faults
    redundant_sensors: dict = dataclasses.field(default_factory=dict)   # channel -> vote weights
    sensor_noise: dict = dataclasses.field(default_factory=dict)        # channel -> σ (channel unit)
    seed: int = 0                         # sensor noise
    path: str = ""
    loop: LoopConfig = LoopConfig()       # what the FCC drives and tracks ([fcc] too)
    operating_points: tuple = ()          # OperatingPointChange: scheduled moves of the trim point (GTM)

    @property
    def samples(self) -> int:
        return self.run_config().samples

    @property
    def period_usec(self) -> int:
        return self.run_config().period_usec

    # -- what each service takes of it ---------------------------------------------------------
    def run_config(self) -> RunConfig:
        return RunConfig(self.name, self.vehicle_id, self.period_s, self.duration_s, self.clock)

    def plant_config(self) -> PlantConfig:
        return PlantConfig(self.model, self.period_s, self.plant, self.seed, self.damage, self.faults,
                           self.redundant_sensors, self.sensor_noise, self.operating_points)

    def plant_node_config(self) -> PlantNodeConfig:
        return PlantNodeConfig(self.run_config(), self.lockstep, self.plant_config())

    def fcc_node_config(self) -> FccNodeConfig:
        return FccNodeConfig(self.run_config(), self.loop, self.fcc, self.reference)

    def detector_node_config(self) -> DetectorNodeConfig:
        return DetectorNodeConfig(self.run_config(), self.detector)

    def preflight(self, model=None) -> None:
        """Build what the services will build from this scenario, before any process starts: the
        plant model (its trim), the operating point, the FCC's controller and the detector system.
        ScenarioError names the part that refuses ("fcc: ...", "detector: ..."): the checks the
        controllers and detectors make of their settings against the aircraft run here too, so that
        `ftc campaign check` and `ftc up` refuse what the FCC would refuse at start-up.
        model: the plant model, when the caller has built one already."""
        from detector_service.system import DetectorSystem
        from fcc_service.controller import FlightController
        from plant_service import trim

        plant = self.plant_config()
        try:
            model = model or trim.model_for(plant)
            op = trim.operating_point(model, trim.schedule(plant))
        except ValueError as exc:
            raise ScenarioError(f"plant: {exc}") from exc
        for part, build in (("fcc", lambda: FlightController(op, self.loop, self.fcc)),
                            ("detector", lambda: DetectorSystem(op, self.detector))):
            try:
                build()
            except ValueError as exc:        # DesignError too
                message = str(exc) if str(exc).startswith(f"{part}.") else f"{part}: {exc}"
                raise ScenarioError(message) from exc

    def design_models(self, realistic: bool | None = None, outputs: str | None = None,
                      inputs: tuple[str, ...] | None = None) -> dict[str, tuple]:
        """plant_service.trim.design_models for the FCC's loop: outputs and inputs default to [fcc]'s."""
        from plant_service import trim

        return trim.design_models(self.plant_config(), realistic, outputs or "; ".join(self.loop.outputs) or None,
                                  tuple(inputs or self.loop.inputs) or None)


def _get(table: dict, key: str, kind, where: str, default=dataclasses.MISSING):
    if key not in table:
        if default is dataclasses.MISSING:
            raise ScenarioError(f"{where}.{key}: required field missing")
        return default
    value = table[key]
    if kind is float and isinstance(value, int) and not isinstance(value, bool):
        value = float(value)
    if not isinstance(value, kind) or isinstance(value, bool) and kind is not bool:
        raise ScenarioError(f"{where}.{key}: expected {kind.__name__}, got {type(value).__name__} {value!r}")
    if kind is float and not math.isfinite(value):
        raise ScenarioError(f"{where}.{key}: must be finite, got {value}")
    return value


def _dataclass_from(cls, table: dict, where: str, base=None, **fixed):
    """Build a config dataclass from a TOML table, checking each value against the field's default:
    numbers must be finite numbers, sequences must be lists of finite numbers (or of such lists),
    or of strings where the default is. base: an instance whose values stand for the fields the
    table leaves out (else the class defaults)."""
    names = {f.name: f for f in dataclasses.fields(cls)}
    unknown = set(table) - set(names) - set(fixed)
    if unknown:
        raise ScenarioError(f"{where}: unknown fields {sorted(unknown)}; known: {sorted(set(names) - set(fixed))}")
    values = dict(fixed)
    for key, raw in table.items():
        default = names[key].default
        if isinstance(default, bool):
            values[key] = _get(table, key, bool, where)
        elif isinstance(default, str):
            values[key] = _get(table, key, str, where)
        elif isinstance(default, (int, float)):
            values[key] = _get(table, key, float if isinstance(default, float) else int, where)
        elif isinstance(default, tuple) and "str" in str(names[key].type):
            if not (isinstance(raw, list) and all(isinstance(v, str) for v in raw)):
                raise ScenarioError(f"{where}.{key}: expected a list of strings, got {raw!r}")
            values[key] = tuple(raw)
        else:
            values[key] = _numbers(raw, f"{where}.{key}")
    missing = [f.name for f in dataclasses.fields(cls) if f.name not in values
               and f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING]
    if missing:
        raise ScenarioError(f"{where}: required fields missing: {', '.join(missing)}")
    try:
        return cls(**values) if base is None else dataclasses.replace(base, **values)
    except TypeError as exc:
        raise ScenarioError(f"{where}: {exc}") from exc


def _numbers(raw, where: str):
    """A list (of lists) of finite numbers as nested tuples of floats."""
    if isinstance(raw, list):
        return tuple(_numbers(v, f"{where}[{i}]") for i, v in enumerate(raw))
    if isinstance(raw, (int, float)) and not isinstance(raw, bool) and math.isfinite(raw):
        return float(raw)
    raise ScenarioError(f"{where}: expected a finite number or a list of them, got {raw!r}")


def _tuples(raw, where: str, fields: tuple[str, ...]) -> tuple:
    """A list of [f1, f2, ...] lists of finite numbers, as tuples of floats."""
    shape = f"[{', '.join(fields)}]"
    if not isinstance(raw, list):
        raise ScenarioError(f"{where}: expected a list of {shape}, got {raw!r}")
    out = []
    for i, item in enumerate(raw):
        if not (isinstance(item, list) and len(item) == len(fields)
                and all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in item)):
            raise ScenarioError(f"{where}[{i}]: expected {shape} (finite numbers), got {item!r}")
        out.append(tuple(float(v) for v in item))
    return tuple(out)


def _reference(table: dict, n_outputs: int) -> Reference:
    channels, offsets, steps, doublets = [], [], [], []
    names = REFERENCE_CHANNELS[:n_outputs]
    for name in names:
        channels.append(_tuples(table.get(name, []), f"reference.{name}",
                                ("amplitude_rad", "frequency_radps", "phase_rad")))
        offsets.append(_get(table, f"{name}_offset_rad", float, "reference", 0.0))
        steps.append(_tuples(table.get(f"{name}_steps", []), f"reference.{name}_steps", ("amplitude_rad", "at_s")))
        doublets.append(_tuples(table.get(f"{name}_doublets", []), f"reference.{name}_doublets",
                                ("amplitude_rad", "start_s", "width_s")))
        for i, (_, _, width) in enumerate(doublets[-1]):
            if width <= 0:
                raise ScenarioError(f"reference.{name}_doublets[{i}]: width_s must be > 0, got {width}")
    known = {f"{n}{suffix}" for n in names for suffix in ("", "_offset_rad", "_steps", "_doublets")}
    unknown = set(table) - known
    if unknown:
        raise ScenarioError(f"reference: unknown fields {sorted(unknown)}; known: {sorted(known)}")
    return Reference(tuple(channels), tuple(offsets), tuple(steps), tuple(doublets))


WIND_FIELDS = ("north_ftps", "east_ftps", "down_ftps", "sigma_u_ftps", "sigma_v_ftps", "sigma_w_ftps",
               "scale_length_ft", "periodic_north_ftps", "periodic_east_ftps", "periodic_down_ftps",
               "periodic_freq_radps")
SENSOR_FIELDS = {"gain": float, "bias": float, "signal_bias": float, "signal_freq_radps": float,
                 "drift_per_s": float, "stuck": bool, "noise_std": float}


def _faults(raw, duration_s: float):
    """[[faults]]: kind = "damage" (case), "actuator" (surface, mode, value), "sensor" (channel
    and SENSOR_FIELDS) or "wind" (WIND_FIELDS); each with at_s and an optional clear_s."""
    from plant_service.faults import ActuatorFault, SensorFault, Wind

    if not isinstance(raw, list):
        raise ScenarioError("faults: expected an array of tables [[faults]]")
    damage, events = [], []
    for i, f in enumerate(raw):
        where = f"faults[{i}]"
        kind = _get(f, "kind", str, where)
        at_s = _get(f, "at_s", float, where)
        clear_s = _get(f, "clear_s", float, where, None)
        if not 0 <= at_s <= duration_s:
            raise ScenarioError(f"{where}.at_s: must be within the run [0, {duration_s}] s, got {at_s}")
        if clear_s is not None and not at_s < clear_s:
            raise ScenarioError(f"{where}.clear_s: must come after at_s = {at_s}, got {clear_s}")
        common = {"kind", "at_s", "clear_s"}
        try:
            if kind == "damage":
                fields = common | {"case"}
                damage.append(DamageEvent(_get(f, "case", int, where), at_s, clear_s))
            elif kind == "actuator":
                fields = common | {"surface", "mode", "value"}
                fault = ActuatorFault(_get(f, "mode", str, where), _get(f, "value", float, where, 0.0))
                events.append(FaultEvent(kind, _get(f, "surface", str, where), fault, at_s, clear_s))
            elif kind == "sensor":
                fields = common | {"channel"} | set(SENSOR_FIELDS)
                values = {k: _get(f, k, t, where) for k, t in SENSOR_FIELDS.items() if k in f}
                events.append(FaultEvent(kind, _get(f, "channel", str, where), SensorFault(**values), at_s, clear_s))
            elif kind == "wind":
                fields = common | set(WIND_FIELDS)
                values = {k: _get(f, k, float, where) for k in WIND_FIELDS if k in f}
                events.append(FaultEvent(kind, "air", Wind(**values), at_s, clear_s))
            else:
                raise ScenarioError(f"{where}.kind: must be damage, actuator, sensor or wind, got {kind!r}")
        except ValueError as exc:
            if isinstance(exc, ScenarioError):
                raise
            raise ScenarioError(f"{where}: {exc}") from exc
        extra = set(f) - fields
        if extra:
            raise ScenarioError(f"{where}: unknown fields {sorted(extra)} for kind {kind!r}")
    return damage, events


CALIBRATIONS = Path(__file__).with_name("calibrations")
# what a calibration file may set: the values `ftc calibrate` and bench/detector_tradeoff.py measure
CALIBRATED_FIELDS = ("inputs", "state_scale", "input_scale", "coupling_drift", "healthy_threshold",
                     "damaged_threshold", "kinematic_thresholds", "effectiveness_baseline")


def calibrated_detector_table(table) -> dict:
    """[detector] with `calibration = "<name>"` resolved: the fields of ftc_stack/calibrations/<name>.toml,
    then the table's own on top (one source of truth for numbers measured once per operating point)."""
    if not isinstance(table, dict) or "calibration" not in table:
        return table
    name = table["calibration"]
    known = sorted(p.stem for p in CALIBRATIONS.glob("*.toml"))
    if name not in known:
        raise ScenarioError(f"detector.calibration: unknown calibration {name!r}; known: {known}")
    path = CALIBRATIONS / f"{name}.toml"
    try:
        values = tomllib.loads(path.read_text())
    except (OSError, tomllib.TOMLDecodeError) as exc:
        raise ScenarioError(f"detector.calibration: cannot read {path}: {exc}") from exc
    extra = set(values) - set(CALIBRATED_FIELDS)
    if extra:
        raise ScenarioError(f"detector.calibration: {path} sets {sorted(extra)}; a calibration holds only "
                            f"{list(CALIBRATED_FIELDS)}")
    return {**values, **{k: v for k, v in table.items() if k != "calibration"}}


TABLES = ("scenario", "faults", "reference", "fcc", "detector", "lockstep", "plant", "sensors", "operating_points")


def parse(text: str, path: str = "<string>") -> Scenario:
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{path}: {exc}") from exc
    return from_tables(raw, path)


def from_tables(raw: dict, path: str = "<tables>") -> Scenario:
    """A scenario from already-parsed TOML tables (what `parse` reads, or what a campaign builds)."""
    unknown = set(raw) - set(TABLES)
    if unknown:
        raise ScenarioError(f"{path}: unknown tables {sorted(unknown)}")
    s = raw.get("scenario")
    if not isinstance(s, dict):
        raise ScenarioError(f"{path}: [scenario] table missing")
    name = _get(s, "name", str, "scenario")
    vehicle_id = _get(s, "vehicle_id", int, "scenario", 1)
    if not 1 <= vehicle_id <= 254:
        raise ScenarioError(f"scenario.vehicle_id: must be 1..254 (MAVLink system id), got {vehicle_id}")
    model = _get(s, "model", str, "scenario", "linear")
    if model not in MODELS:
        raise ScenarioError(f"scenario.model: must be one of {MODELS}, got {model!r}")
    period_s = _get(s, "period_s", float, "scenario")
    duration_s = _get(s, "duration_s", float, "scenario")
    if not 0 < period_s <= 1:
        raise ScenarioError(f"scenario.period_s: must be in (0, 1] s, got {period_s}")
    if abs(period_s * 1e6 - round(period_s * 1e6)) > 1e-6:
        raise ScenarioError(f"scenario.period_s: must be a whole number of microseconds, got {period_s}")
    if not duration_s > 0:
        raise ScenarioError(f"scenario.duration_s: must be > 0, got {duration_s}")
    clock = _get(s, "clock", str, "scenario", "lockstep")
    if clock not in CLOCKS:
        raise ScenarioError(f"scenario.clock: must be one of {CLOCKS}, got {clock!r}")
    extra = set(s) - {"name", "vehicle_id", "model", "period_s", "duration_s", "clock", "seed"}
    if extra:
        raise ScenarioError(f"scenario: unknown fields {sorted(extra)}")

    damage, events = _faults(raw.get("faults", []), duration_s)

    fcc_table = dict(raw.get("fcc", {}))
    loop = _loop_config({k: fcc_table.pop(k) for k in LOOP_FIELDS if k in fcc_table})
    reference = _reference(raw.get("reference", {}), len(loop.outputs) or 2)
    fcc = _dataclass_from(MracConfig, fcc_table, "fcc")
    detector_table = calibrated_detector_table(raw.get("detector", {}))
    detector = _dataclass_from(DetectorConfig, detector_table, "detector", period_s=period_s)
    ls = raw.get("lockstep", {})
    unknown = set(ls) - {f.name for f in dataclasses.fields(LockstepConfig)}
    if unknown:
        raise ScenarioError(f"lockstep: unknown fields {sorted(unknown)}")
    participants = tuple(_get(ls, "participants", list, "lockstep", list(LOCKSTEP_PARTICIPANTS)))
    bad = set(participants) - set(KNOWN_PARTICIPANTS)
    if bad:
        raise ScenarioError(f"lockstep.participants: unknown services {sorted(bad)}; known {KNOWN_PARTICIPANTS}")
    lockstep = LockstepConfig(participants, _get(ls, "credit_window_samples", int, "lockstep", 50),
                        _get(ls, "timeout_s", float, "lockstep", 5.0),
                        _get(ls, "safe_hold_max_s", float, "lockstep", 60.0))
    if lockstep.credit_window_samples < 1 or not lockstep.timeout_s > 0 or not lockstep.safe_hold_max_s >= 0:
        raise ScenarioError("lockstep: credit_window_samples must be >= 1, timeout_s > 0, safe_hold_max_s >= 0")
    plant_table = raw.get("plant", {})
    allowed = PLANT_OPTIONS[model]
    extra = set(plant_table) - set(allowed)
    if extra:
        raise ScenarioError(f"plant: unknown fields {sorted(extra)} for model {model!r}; known: {sorted(allowed)}")
    plant = {key: _get(plant_table, key, kind, "plant") for key, kind in allowed.items() if key in plant_table}
    for option in ("dead_zone_deg", "backlash_deg"):
        for servo, width in plant.get(option, {}).items():
            pair = [width] if isinstance(width, (int, float)) and not isinstance(width, bool) else width
            if not (isinstance(pair, list) and len(pair) in (1, 2) and all(
                    isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in pair)
                    and (pair[0] >= 0 if len(pair) == 1 else pair[0] <= 0 <= pair[1])):
                raise ScenarioError(f"plant.{option}.{servo}: a half-width >= 0 or [b_l, b_r] with "
                                    f"b_l <= 0 <= b_r, got {width!r}")
    for servo, pair in plant.get("sja", {}).items():
        if not (isinstance(pair, list) and len(pair) == 2 and all(
                isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in pair)
                and pair[0] > 0):
            raise ScenarioError(f"plant.sja.{servo}: [θ1, θ2] with θ1 > 0, got {pair!r}")
    sensors = raw.get("sensors", {})
    if not isinstance(sensors, dict) or set(sensors) - {"redundant", "noise_std"}:
        raise ScenarioError("sensors: expected only `redundant = {channel = [weights], ...}` and "
                            "`noise_std = {channel = sigma, ...}`")
    redundant = _channel_table(sensors, "redundant")
    for channel, weights in redundant.items():
        if not isinstance(weights, tuple) or not weights or min(weights) <= 0 or abs(sum(weights) - 1) > 1e-9:
            raise ScenarioError(f"sensors.redundant.{channel}: weights must be > 0 and sum to 1, got {weights}")
    noise = _channel_table(sensors, "noise_std")
    for channel, sigma in noise.items():
        if not isinstance(sigma, float) or sigma < 0:
            raise ScenarioError(f"sensors.noise_std.{channel}: must be a number >= 0, got {sigma}")
    return Scenario(name, vehicle_id, model, period_s, duration_s, clock, tuple(damage), reference, fcc,
                    detector, lockstep, plant, tuple(events), redundant, noise, _get(s, "seed", int, "scenario", 0),
                    path, loop, _operating_points(raw.get("operating_points", []), model, duration_s))


def _operating_points(raw, model: str, duration_s: float) -> tuple:
    """[[operating_points]]: at_s, eas_kts, ramp_s (GTM only), in time order, each ramp done before the next."""
    if not isinstance(raw, list):
        raise ScenarioError("operating_points: expected an array of tables [[operating_points]]")
    if raw and model != "gtm":
        raise ScenarioError(f"operating_points: only the nonlinear GTM can be trimmed elsewhere, not {model!r}")
    changes = []
    for i, t in enumerate(raw):
        where = f"operating_points[{i}]"
        extra = set(t) - {"at_s", "eas_kts", "ramp_s"}
        if extra:
            raise ScenarioError(f"{where}: unknown fields {sorted(extra)}")
        c = OperatingPointChange(_get(t, "at_s", float, where), _get(t, "eas_kts", float, where),
                                 _get(t, "ramp_s", float, where, 20.0))
        start = changes[-1].at_s + changes[-1].ramp_s if changes else 0.0
        if not (start <= c.at_s <= duration_s and c.ramp_s > 0 and 60.0 <= c.eas_kts <= 150.0):
            raise ScenarioError(f"{where}: need at_s in [{start}, {duration_s}] (after the previous ramp), "
                                f"ramp_s > 0, eas_kts in [60, 150]; got {c}")
        changes.append(c)
    return tuple(changes)


LOOP_FIELDS = tuple(f.name for f in dataclasses.fields(LoopConfig))


def _loop_config(table: dict) -> LoopConfig:
    values = {}
    for key in ("inputs", "outputs"):
        if key in table:
            items = table[key]
            if not isinstance(items, list) or not all(isinstance(v, str) for v in items):
                raise ScenarioError(f"fcc.{key}: expected a list of strings, got {items!r}")
            values[key] = tuple(items)
    for key in ("adapt_delay_gains", "reference_unit_dc_gain"):
        if key in table:
            values[key] = _get(table, key, bool, "fcc")
    for key in ("autothrottle_kp_per_ftps", "autothrottle_ki_per_ft", "reengage_fade_s", "heading_to_bank_kp",
                "heading_to_bank_ki_per_s"):
        if key in table:
            values[key] = _get(table, key, float, "fcc")
            if values[key] < 0:
                raise ScenarioError(f"fcc.{key}: must be >= 0, got {values[key]}")
    if "adaptation_weights" in table:
        weights = table["adaptation_weights"]
        if not isinstance(weights, dict) or not all(isinstance(v, (int, float)) and not isinstance(v, bool)
                                                    for v in weights.values()):
            raise ScenarioError(f"fcc.adaptation_weights: expected a table of state name = weight, got {weights!r}")
        values["adaptation_weights"] = tuple((k, float(v)) for k, v in weights.items())
    if "law" in table:
        values["law"] = _get(table, "law", str, "fcc")
        if values["law"] not in LAWS:
            raise ScenarioError(f"fcc.law: expected one of {list(LAWS)}, got {values['law']!r}")
    for key, base in (("continuous", ContinuousMracConfig()), ("sensor", SensorMracConfig()),
                      ("piecewise", PiecewiseConfig()), ("disturbance", DISTURBANCE_REJECTION),
                      ("inverse", InverseMracConfig())):
        if key in table:
            if not isinstance(table[key], dict):
                raise ScenarioError(f"fcc.{key}: expected a table, got {table[key]!r}")
            values[key] = _dataclass_from(type(base), table[key], f"fcc.{key}", base)
    loop = LoopConfig(**values)
    if loop.outputs and len(loop.outputs) > len(REFERENCE_CHANNELS):
        raise ScenarioError(f"fcc.outputs: at most {len(REFERENCE_CHANNELS)} outputs, got {len(loop.outputs)}")
    if loop.inputs and loop.outputs and len(loop.inputs) != len(loop.outputs):
        raise ScenarioError(f"fcc: {len(loop.inputs)} inputs for {len(loop.outputs)} outputs; the design needs "
                            "as many of each")
    return loop


def _channel_table(sensors: dict, name: str) -> dict:
    table = sensors.get(name, {})
    if not isinstance(table, dict):
        raise ScenarioError(f"sensors.{name}: expected a table {{channel = ...}}")
    return {c: _numbers(v, f"sensors.{name}.{c}") for c, v in table.items()}


def load(path: str | Path) -> Scenario:
    try:
        text = Path(path).read_text()
    except OSError as exc:
        raise ScenarioError(f"cannot read scenario {path}: {exc}") from exc
    return parse(text, str(path))


DEFAULT_SCENARIO = Path(__file__).with_name("scenarios") / "case1_linear.toml"


def variant_text(base: Path = None, **overrides) -> str:
    """The text of a scenario file with fields replaced: `duration_s=20.0` for [scenario],
    `lockstep__timeout_s=2.0` for another table (table__field)."""
    lines = Path(base or DEFAULT_SCENARIO).read_text().splitlines()
    out, section = [], None
    for line in lines:
        stripped = line.strip()
        if stripped.startswith("["):
            section = stripped
        key = stripped.split("=", 1)[0].strip() if "=" in stripped else None
        full = f"{section}.{key}"
        replaced = False
        for name, value in overrides.items():
            table, field = name.split("__") if "__" in name else ("scenario", name)
            if full == f"[{table}].{field}":
                out.append(f"{field} = {value!r}".replace("'", '"'))
                replaced = True
        if not replaced:
            out.append(line)
    return "\n".join(out) + "\n"
