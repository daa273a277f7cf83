"""Scenario files (TOML): what to fly, for how long, with which faults, reference and tunables.

One file is read by every service; each takes its own table. Every field, its type, range and
default is in docs/reference/scenario-fields.md (generated from ftc_stack/schema.py; `ftc schema`
prints the JSON schema). Validation is strict: an unknown field, a wrong type, NaN or a value out of
range is refused with the file, line and dotted field path ("case.toml:12: detector.damage.window_s: ...").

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
    [detector]   inputs, state_scale, input_scale (what the detectors watch and how it is scaled);
                 calibration = "<name>" takes the measured scales and thresholds of
                 ftc_stack/calibrations/<name>.toml (`gtm_90kt`, `gtm_100kt`; `gtm`: both as a
                 speed schedule, interpolated at [plant] eas_kts) under the table's own
                 fields; one sub-table per detector, each field with one default
                 (detector_service.config):
    [detector.damage]         §11.3.2's two models and decision rule (window_s, hold_s, latch, ...)
    [detector.actuators]      the actuator-failure monitor
    [detector.sensor_bank]    chapter 12's sensor-bias bank
    [detector.output_sensor]  §12.2.2.2's output-sensor check
    [detector.kinematic]      the kinematic sensor bank (thresholds)
    [detector.effectiveness]  the control-effectiveness monitor (baseline)
    [detector.front]          the damage front: one sampled model per damage case (thresholds, sigma,
                              whitening: the calibrated noise model of its innovations; air_data:
                              the gust the airspeed and α, β vanes measure predicted, on by default)
                 A flat field from before the sub-tables (damage_window_s) is refused with where it
                 moved ("moved: write it as window_s in [detector.damage]").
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
import json
import tomllib
import typing
from dataclasses import dataclass
from pathlib import Path

from detector_service import hypothesis_bank
from detector_service.config import DetectorConfig, DetectorNodeConfig
from fcc_service.config import REFERENCE_CHANNELS, FccNodeConfig, Reference
from fcc_service.controller import LoopConfig
from fcc_service.ct_mrac import DISTURBANCE_REJECTION
from fcc_service.mrac import MracConfig
from ftc_bus.errors import ConfigError
from ftc_bus.lockstep import KNOWN_PARTICIPANTS, LockstepConfig, RunConfig
from ftc_stack import schema, toml_lines
from plant_service.config import DamageEvent, FaultEvent, PlantConfig, PlantNodeConfig


class ScenarioError(ConfigError):
    """A scenario that does not fit its schema or its checks: field is the offending field's path
    in the tables (("faults", 0, "at_s")), () when no one field is to blame."""

    def __init__(self, problem: str, field: tuple = (), where: str = ""):
        message = f"{schema.dotted(field)}: {problem}" if field else problem
        super().__init__(f"{where}: {message}" if where else message)
        self.field, self.problem = field, problem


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
        ScenarioError names the part that refuses (field ("fcc",), ("detector",)): the checks the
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
            raise ScenarioError(str(exc), ("plant",)) from exc
        for part, build in (("fcc", lambda: FlightController(op, self.loop, self.fcc)),
                            ("detector", lambda: DetectorSystem(op, self.detector))):
            try:
                build()
            except ValueError as exc:        # DesignError too
                raise ScenarioError(str(exc), (part,)) from exc

    def design_models(self, realistic: bool | None = None, outputs: str | None = None,
                      inputs: tuple[str, ...] | None = None) -> dict[str, tuple]:
        """plant_service.trim.design_models for the FCC's loop: outputs and inputs default to [fcc]'s."""
        from plant_service import trim

        return trim.design_models(self.plant_config(), realistic, outputs or "; ".join(self.loop.outputs) or None,
                                  tuple(inputs or self.loop.inputs) or None)


CALIBRATIONS = Path(__file__).with_name("calibrations")
# what a calibration file may set: the values `ftc calibrate` and bench/detector_tradeoff.py measure
CALIBRATED_FIELDS = {"inputs": None, "state_scale": None, "input_scale": None,
                     "damage": ("coupling_drift", "healthy_threshold", "damaged_threshold"),
                     "kinematic": ("thresholds",), "effectiveness": ("baseline",),
                     "front": ("thresholds", "sigma", "whitening")}
# a calibration file with [[points]] (eas_kts, calibration) is a speed schedule of such files


def _calibration_file(name: str) -> dict:
    """The tables of ftc_stack/calibrations/<name>.toml (ScenarioError: unknown or unreadable)."""
    known = sorted(p.stem for p in CALIBRATIONS.glob("*.toml"))
    if name not in known:
        raise ScenarioError(f"unknown calibration {name!r}; known: {known}", ("detector", "calibration"))
    path = CALIBRATIONS / f"{name}.toml"
    try:
        return tomllib.loads(path.read_text())
    except (OSError, tomllib.TOMLDecodeError) as exc:
        raise ScenarioError(f"cannot read {path}: {exc}", ("detector", "calibration")) from exc


def _calibrated_values(name: str) -> dict:
    """One operating point's measured values, checked to hold only CALIBRATED_FIELDS."""
    values = _calibration_file(name)
    for key, value in values.items():
        allowed = CALIBRATED_FIELDS.get(key, ())
        if allowed is not None and not (isinstance(value, dict) and set(value) <= set(allowed)):
            raise ScenarioError(f"{CALIBRATIONS / name}.toml sets {key} = {value!r}; a calibration holds only "
                                f"{CALIBRATED_FIELDS}", ("detector", "calibration"))
    return values


def _mixed(a, b, w: float, where: str):
    """(1 − w) a + w b for numbers and lists of them, table by table; anything else must be equal."""
    if isinstance(a, dict) and isinstance(b, dict) and set(a) == set(b):
        return {k: _mixed(a[k], b[k], w, f"{where}.{k}") for k in a}
    if isinstance(a, list) and isinstance(b, list) and len(a) == len(b):
        return [_mixed(x, y, w, where) for x, y in zip(a, b)]
    if isinstance(a, (int, float)) and isinstance(b, (int, float)) and not isinstance(a, bool):
        return (1 - w) * a + w * b
    if a == b:
        return a
    raise ScenarioError(f"the scheduled calibrations differ in {where} ({a!r} against {b!r}): only numbers "
                        "interpolate", ("detector", "calibration"))


def _scheduled_values(name: str, points: list, tables: dict) -> dict:
    """A speed schedule (calibrations/gtm.toml: [[points]] eas_kts, calibration): the values at the
    scenario's [plant] eas_kts, linearly interpolated between the two points bracketing it, and
    the damage front's σ, h_c at every point (detector.front.schedule) for the scenario's
    [[operating_points]] changes to move to (_scheduled_changes checks they are within it)."""
    try:
        ordered = sorted((float(p["eas_kts"]), str(p["calibration"])) for p in points)
    except (KeyError, TypeError, ValueError) as exc:
        raise ScenarioError(f"{name}.toml: every [[points]] needs eas_kts and calibration ({exc})",
                            ("detector", "calibration")) from exc
    plant = tables.get("plant", {})
    if not isinstance(plant, dict) or "eas_kts" not in plant:
        raise ScenarioError(f"the speed-scheduled calibration {name!r} needs [plant] eas_kts to interpolate at",
                            ("detector", "calibration"))
    speeds = tuple(v for v, _n in ordered)
    values = [_calibrated_values(n) for _v, n in ordered]
    try:
        i, j, w = hypothesis_bank.interpolation(speeds, float(plant["eas_kts"]))
    except (TypeError, ValueError) as exc:
        raise ScenarioError(f"calibration {name!r}: {exc}", ("detector", "calibration")) from exc
    merged = _mixed(values[i], values[j], w, "")
    if all("front" in v for v in values):
        merged.setdefault("front", {})["schedule"] = [
            {"eas_kts": v, **{k: c["front"][k] for k in ("sigma", "thresholds", "whitening") if k in c["front"]}}
            for v, c in zip(speeds, values)]
    return merged


def calibrated_detector_table(table, tables: dict | None = None) -> dict:
    """[detector] with `calibration = "<name>"` resolved: the values of ftc_stack/calibrations/<name>.toml
    (or, for a speed schedule such as gtm.toml, interpolated at the scenario's airspeed: tables are
    the scenario's), then the table's own on top, sub-table by sub-table (one source of truth for
    numbers measured once per operating point)."""
    if not isinstance(table, dict) or "calibration" not in table:
        return table
    name = table["calibration"]
    points = _calibration_file(name).get("points")
    values = _scheduled_values(name, points, tables or {}) if points is not None else _calibrated_values(name)
    merged = {**values}
    for key, value in table.items():
        if key != "calibration":
            mergeable = isinstance(value, dict) and isinstance(merged.get(key), dict)
            merged[key] = {**merged[key], **value} if mergeable else value
    return merged


# the flat [detector] fields before the sub-tables (CHANGELOG 0.4): old name -> (table, name)
_FLAT_PREFIXES = {"damage": "", "actuators": "actuator_", "sensor_bank": "sensor_", "output_sensor": "output_sensor_",
                  "kinematic": "kinematic_", "effectiveness": "effectiveness_"}
MOVED_DETECTOR_FIELDS = {**{f"{prefix}{f.name}": (table, f.name) for table, prefix in _FLAT_PREFIXES.items()
                            for f in dataclasses.fields(typing.get_type_hints(DetectorConfig)[table])},
                         "damage_hold_s": ("damage", "hold_s"), "damage_latch": ("damage", "latch")}


def _refuse_moved_fields(table) -> None:
    for key in table if isinstance(table, dict) else ():
        if key in MOVED_DETECTOR_FIELDS and not isinstance(table[key], dict):
            sub, name = MOVED_DETECTOR_FIELDS[key]
            raise ScenarioError(f"moved: write it as {name} in [detector.{sub}]", ("detector", key))


def parse(text: str, path: str = "<string>") -> Scenario:
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{path}: {exc}") from exc
    try:
        return from_tables(raw, path)
    except ScenarioError as exc:       # named by the line that set the field
        line = toml_lines.line_of(toml_lines.key_lines(text), exc.field)
        raise ScenarioError(exc.problem, exc.field, f"{path}:{line}" if line else path) from exc


def from_tables(raw: dict, path: str = "<tables>") -> Scenario:
    """A scenario from already-parsed TOML tables (what `parse` reads, or what a campaign builds).
    ScenarioError names the field (exc.field, its path in the tables) and the problem."""
    tables = dict(raw)
    _refuse_moved_fields(tables.get("detector"))
    if "detector" in tables:
        tables["detector"] = calibrated_detector_table(tables["detector"], tables)
    fcc = tables.get("fcc")
    if isinstance(fcc, dict) and isinstance(fcc.get("disturbance"), dict):    # chapter 9's defaults under it
        tables["fcc"] = {**fcc, "disturbance": {**dataclasses.asdict(DISTURBANCE_REJECTION), **fcc["disturbance"]}}
    try:
        f = schema.validate(tables)
        plant = _plant(raw.get("plant", {}), f.scenario.model)
    except schema.SchemaError as exc:
        raise ScenarioError(exc.problem, exc.field) from exc
    s = f.scenario
    if abs(s.period_s * 1e6 - round(s.period_s * 1e6)) > 1e-6:
        raise ScenarioError(f"must be a whole number of microseconds, got {s.period_s}", ("scenario", "period_s"))
    damage, events = _faults(f.faults, s.duration_s)
    loop = _loop(f.fcc)
    return Scenario(s.name, s.vehicle_id, s.model, s.period_s, s.duration_s, s.clock, tuple(damage),
                    _reference(f.reference, len(loop.outputs) or 2),
                    MracConfig(**{k: getattr(f.fcc, k) for k in schema.MRAC_FIELDS}),
                    DetectorConfig(s.period_s, **{k: getattr(f.detector, k) for k in type(f.detector).model_fields}),
                    _lockstep(f.lockstep), plant, tuple(events), _redundant(f.sensors.redundant),
                    dict(f.sensors.noise_std), s.seed, path, loop,
                    _scheduled_changes(_operating_points(f.operating_points, s.model, s.duration_s),
                                       f.detector.front))


def _faults(entries, duration_s: float) -> tuple[list, list]:
    """[[faults]]: kind = "damage" (case), "actuator" (surface, mode, value), "sensor" (channel and
    the SensorFault fields) or "wind" (the Wind fields); each with at_s and an optional clear_s."""
    from plant_service.faults import ActuatorFault, SensorFault, Wind

    damage, events = [], []
    for i, f in enumerate(entries):
        if not f.at_s <= duration_s:
            raise ScenarioError(f"must be within the run [0, {duration_s}] s, got {f.at_s}", ("faults", i, "at_s"))
        if f.clear_s is not None and not f.at_s < f.clear_s:
            raise ScenarioError(f"must come after at_s = {f.at_s}, got {f.clear_s}", ("faults", i, "clear_s"))
        values = f.model_dump(exclude={"kind", "at_s", "clear_s", "surface", "channel"})
        try:
            if f.kind == "damage":
                damage.append(DamageEvent(f.case, f.at_s, f.clear_s))
            elif f.kind == "actuator":
                events.append(FaultEvent(f.kind, f.surface, ActuatorFault(**values), f.at_s, f.clear_s))
            elif f.kind == "sensor":
                events.append(FaultEvent(f.kind, f.channel, SensorFault(**values), f.at_s, f.clear_s))
            else:
                events.append(FaultEvent(f.kind, "air", Wind(**values), f.at_s, f.clear_s))
        except ValueError as exc:            # the fault's own checks (a mode, a hard-over's side)
            raise ScenarioError(str(exc), ("faults", i)) from exc
    return damage, events


def _loop(fcc) -> LoopConfig:
    loop = LoopConfig(**{k: getattr(fcc, k) for k in schema.LOOP_FIELDS if k != "adaptation_weights"},
                      adaptation_weights=tuple(fcc.adaptation_weights.items()))
    if len(loop.outputs) > len(REFERENCE_CHANNELS):
        raise ScenarioError(f"at most {len(REFERENCE_CHANNELS)} outputs, got {len(loop.outputs)}", ("fcc", "outputs"))
    if loop.inputs and loop.outputs and len(loop.inputs) != len(loop.outputs):
        raise ScenarioError(f"{len(loop.inputs)} inputs for {len(loop.outputs)} outputs; the design needs as many "
                            "of each", ("fcc", "inputs"))
    return loop


def _reference(table, n_outputs: int) -> Reference:
    """Output i tracks channel i of REFERENCE_CHANNELS: a channel past the loop's outputs is refused."""
    tracked = REFERENCE_CHANNELS[:n_outputs]
    for key in table.model_fields_set:
        if key.split("_")[0] not in tracked:
            raise ScenarioError(f"the loop has {n_outputs} outputs: it tracks {list(tracked)} only", ("reference", key))
    return Reference(*(tuple(getattr(table, f"{name}{suffix}") for name in tracked)
                       for suffix in ("", "_offset_rad", "_steps", "_doublets")))


def _lockstep(lockstep: LockstepConfig) -> LockstepConfig:
    bad = set(lockstep.participants) - set(KNOWN_PARTICIPANTS)
    if bad:
        raise ScenarioError(f"unknown services {sorted(bad)}; known {KNOWN_PARTICIPANTS}", ("lockstep", "participants"))
    return lockstep


def _plant(table, model: str) -> dict:
    """[plant]: the model's options (schema.PLANT_OPTIONS), as given (the model's defaults for the rest)."""
    options = schema.validate(table, schema.PLANT_OPTIONS[model], at=("plant",)).model_dump(exclude_unset=True)
    for option in ("dead_zone_deg", "backlash_deg"):
        for servo, width in options.get(option, {}).items():
            if isinstance(width, tuple) and not width[0] <= 0 <= width[1]:
                raise ScenarioError(f"[b_l, b_r] needs b_l <= 0 <= b_r, got {list(width)}", ("plant", option, servo))
    return json.loads(json.dumps(options))           # the TOML's own shapes: lists, not tuples


def _scheduled_changes(changes: tuple, front) -> tuple:
    """Each [[operating_points]] change within a speed-scheduled calibration's points."""
    for i, c in enumerate(changes):
        if front.schedule:
            try:
                front.at_speed(c.eas_kts)
            except ValueError as exc:
                raise ScenarioError(f"the detector's calibration schedule: {exc}", ("operating_points", i)) from exc
    return changes


def _redundant(redundant: dict) -> dict:
    for channel, weights in redundant.items():
        if not weights or abs(sum(weights) - 1) > 1e-9:
            raise ScenarioError(f"weights must be > 0 and sum to 1, got {list(weights)}",
                                ("sensors", "redundant", channel))
    return dict(redundant)


def _operating_points(changes: tuple, model: str, duration_s: float) -> tuple:
    """[[operating_points]]: at_s, eas_kts, ramp_s (GTM only), in time order, each ramp done before the next."""
    if changes and model != "gtm":
        raise ScenarioError(f"only the nonlinear GTM can be trimmed elsewhere, not {model!r}", ("operating_points",))
    for i, c in enumerate(changes):
        start = changes[i - 1].at_s + changes[i - 1].ramp_s if i else 0.0
        if not (start <= c.at_s <= duration_s and c.ramp_s > 0 and 60.0 <= c.eas_kts <= 150.0):
            raise ScenarioError(f"need at_s in [{start}, {duration_s}] (after the previous ramp), ramp_s > 0, "
                                f"eas_kts in [60, 150]; got {c}", ("operating_points", i))
    return changes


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
