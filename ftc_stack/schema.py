"""The scenario file's schema (pydantic v2): every table typed, strict, exported as JSON schema.

The tables are the services' own config classes (dataclasses: one definition, one default per
setting), assembled here into the shape of the file. Strict means: an unknown field, a wrong type
(a string for a number, 1 for true), NaN or inf, or a value outside a field's range is refused, with
the path of the field. Validation runs on the file's tables as JSON in pydantic's strict mode (TOML
arrays become tuples, integers are taken for floats, nothing else is coerced).

    validate(tables) -> ScenarioFile, or SchemaError(field path, problem)
    PLANT_OPTIONS[model]: the [plant] table of each model
    json_schema(): the whole file's JSON schema (docs/reference/scenario-schema.json)
"""

from __future__ import annotations

import dataclasses
import json
import typing
from typing import Annotated, Any, Literal, Union

from annotated_types import Ge, Gt, Le
from pydantic import BaseModel, ConfigDict, Field, ValidationError, create_model

from detector_service.config import DetectorConfig
from fcc_service.config import REFERENCE_CHANNELS
from fcc_service.controller import LAWS, LoopConfig
from fcc_service.mrac import MracConfig
from ftc_bus.lockstep import CLOCKS, LockstepConfig
from plant_service.config import MODELS, OperatingPointChange
from plant_service.faults import SensorFault, Wind

STRICT = ConfigDict(extra="forbid", allow_inf_nan=False, frozen=True)


class SchemaError(Exception):
    """A table that does not fit its schema: field is the path of the first offending field."""

    def __init__(self, field: tuple, problem: str):
        super().__init__(f"{dotted(field)}: {problem}" if field else problem)
        self.field, self.problem = field, problem


def dotted(path: tuple) -> str:
    """("faults", 0, "at_s") -> "faults[0].at_s"."""
    out = ""
    for p in path:
        out += f"[{p}]" if isinstance(p, int) else (f".{p}" if out else str(p))
    return out


class Table(BaseModel):
    model_config = STRICT


def _fields_of(cls, skip=(), shapes: dict | None = None) -> dict:
    """A dataclass's fields as pydantic field definitions (type with its constraints, default);
    shapes: (type, default) of fields the file writes in another form than the class holds."""
    hints = typing.get_type_hints(cls, include_extras=True)
    out = {}
    for f in dataclasses.fields(cls):
        if f.name not in skip:
            out[f.name] = (hints[f.name], f.default if f.default is not dataclasses.MISSING else ...)
    return {**out, **(shapes or {})}


# -- [scenario] -------------------------------------------------------------------------------------
class ScenarioTable(Table):
    name: str
    vehicle_id: Annotated[int, Ge(1), Le(254)] = 1        # the MAVLink system id
    model: Literal[MODELS] = "linear"                     # type: ignore[valid-type]
    period_s: Annotated[float, Gt(0), Le(1)]
    duration_s: Annotated[float, Gt(0)]
    clock: Literal[CLOCKS] = "lockstep"                   # type: ignore[valid-type]
    seed: int = 0                                         # sensor noise and turbulence


# -- [[faults]] -------------------------------------------------------------------------------------
class TimedFault(Table):
    at_s: Annotated[float, Ge(0)]
    clear_s: float | None = None


class DamageFault(TimedFault):
    kind: Literal["damage"]
    case: int                                             # the model's damage case


class ActuatorFaultEntry(TimedFault):
    kind: Literal["actuator"]
    surface: str                                          # a servo (ELLOB, RUDU, ...)
    mode: str                                             # plant_service.faults.ACTUATOR_MODES
    value: float = 0.0


SensorFaultEntry = create_model("SensorFaultEntry", __base__=TimedFault, kind=(Literal["sensor"], ...),
                                channel=(str, ...), **_fields_of(SensorFault))
WindEntry = create_model("WindEntry", __base__=TimedFault, kind=(Literal["wind"], ...), **_fields_of(Wind))
FaultEntry = Annotated[Union[DamageFault, ActuatorFaultEntry, SensorFaultEntry, WindEntry],   # type: ignore[valid-type]
                       Field(discriminator="kind")]
FAULT_KINDS = ("damage", "actuator", "sensor", "wind")

# -- [reference]: per output channel, all optional, summed -------------------------------------------
Sinusoid = tuple[float, float, float]                     # amplitude_rad, frequency_radps, phase_rad
Step = tuple[float, float]                                # amplitude_rad, at_s
Doublet = tuple[float, float, Annotated[float, Gt(0)]]    # amplitude_rad, start_s, width_s
ReferenceTable = create_model("ReferenceTable", __base__=Table, **{
    name: definition for channel in REFERENCE_CHANNELS for name, definition in (
        (channel, (tuple[Sinusoid, ...], ())), (f"{channel}_offset_rad", (float, 0.0)),
        (f"{channel}_steps", (tuple[Step, ...], ())), (f"{channel}_doublets", (tuple[Doublet, ...], ())))})

# -- [fcc]: MracConfig's fields and LoopConfig's in one table ------------------------------------------
FccTable = create_model("FccTable", __base__=Table, **_fields_of(MracConfig), **_fields_of(LoopConfig, shapes={
    "adaptation_weights": (dict[str, Annotated[float, Gt(0), Le(1)]], {}),    # state name = Γζ weight
    "law": (Literal[LAWS], "discrete")}))                                    # type: ignore[valid-type]
MRAC_FIELDS = tuple(f.name for f in dataclasses.fields(MracConfig))
LOOP_FIELDS = tuple(f.name for f in dataclasses.fields(LoopConfig))

# -- [detector]: DetectorConfig but its period (the scenario's) --------------------------------------
DetectorTable = create_model("DetectorTable", __base__=Table, **_fields_of(DetectorConfig, skip=("period_s",)))


# -- [sensors], [plant] -----------------------------------------------------------------------------
class SensorsTable(Table):
    redundant: dict[str, tuple[Annotated[float, Gt(0)], ...]] = {}   # channel = vote weights (sum 1)
    noise_std: dict[str, Annotated[float, Ge(0)]] = {}                # channel = σ (the channel's unit)


class LinearPlant(Table):
    pass


DeadZone = Union[Annotated[float, Ge(0)], tuple[float, float]]     # half-width, or [b_l <= 0, b_r >= 0]


class GtmPlant(Table):
    """The nonlinear GTM's options (plant_service.gtm_plant.GTMPlant, whose defaults a field left out takes)."""
    parameter_set: str | None = None                               # "v1308" | "2009"
    eas_kts: float | None = None                                   # the trim point
    altitude_ft: float | None = None
    gamma_deg: float | None = None
    integration_step_s: Annotated[float, Gt(0)] | None = None       # a divisor of period_s
    ideal_actuators: bool | None = None                            # default false: 5 Hz servos, limits, delays
    delay_scale: Annotated[float, Ge(0)] | None = None              # multiplies the 5/10/15 ms loop delays
    dead_zone_deg: dict[str, DeadZone] | None = None               # servo = dead-zone about trim
    backlash_deg: dict[str, DeadZone] | None = None                # servo = backlash, same form
    sja: dict[str, tuple[Annotated[float, Gt(0)], float]] | None = None   # servo = [θ1 > 0, θ2]: chapter 8's SJA


PLANT_OPTIONS: dict[str, type[Table]] = {"linear": LinearPlant, "gtm": GtmPlant}


class ScenarioFile(Table):
    """A scenario file; [plant] is checked against its model's table (PLANT_OPTIONS) apart."""
    scenario: ScenarioTable
    faults: tuple[FaultEntry, ...] = ()
    reference: ReferenceTable = ReferenceTable()          # type: ignore[valid-type]
    fcc: FccTable = FccTable()                            # type: ignore[valid-type]
    detector: DetectorTable                               # type: ignore[valid-type]
    lockstep: LockstepConfig = LockstepConfig()
    plant: dict[str, Any] = {}
    sensors: SensorsTable = SensorsTable()
    operating_points: tuple[OperatingPointChange, ...] = ()


def validate(tables: dict, model: type[BaseModel] = ScenarioFile, at: tuple = ()) -> Any:
    """The tables as `model` (strict JSON mode: TOML's values are JSON's, dates aside), or
    SchemaError for the first problem, its path prefixed by `at`."""
    try:
        text = json.dumps(tables, allow_nan=True)
    except (TypeError, ValueError) as exc:           # a TOML date or time: no field takes one
        raise SchemaError(at, f"not a configuration value: {exc}") from exc
    try:
        return model.model_validate_json(text, strict=True)
    except ValidationError as exc:
        first = exc.errors()[0]
        field = at + _field_path(tables, first["loc"])
        more = len(exc.errors()) - 1
        raise SchemaError(field, _problem(first, model) + (f" (and {more} more)" if more else "")) from exc


def _problem(error: dict, model) -> str:
    """pydantic's message in the words of the other errors: "must be ..., got ...", "unknown field; known: ..."."""
    kind = error["type"]
    if kind in ("missing", "missing_argument"):
        return "required field missing"
    if kind in ("extra_forbidden", "unexpected_keyword_argument"):
        known = _known_fields(model, error["loc"][:-1])
        return "unknown field" + (f"; known: {known}" if known else "")
    message = error["msg"].replace("Input should be", "must be")
    return f"{message}, got {error['input']!r}" if "input" in error else message


def _known_fields(model, loc: tuple) -> list[str] | None:
    """The field names of the table at loc (None where the walk does not reach a table)."""
    kind: Any = model
    for part in loc:
        kind = _table_of(kind)
        if isinstance(kind, dict):
            kind = kind.get(part)
        elif isinstance(part, int) and typing.get_origin(kind) is tuple:
            kind = typing.get_args(kind)[0]
        else:
            member = [m for m in _members(kind) if _table_of(m) is not None and part in _fields(m)]
            kind = member[0] if member else None
        if kind is None:
            return None
    fields = _fields(_table_of(kind))
    return sorted(fields) if fields else None


def _members(kind) -> tuple:
    while typing.get_origin(kind) is Annotated:
        kind = typing.get_args(kind)[0]
    return typing.get_args(kind) if typing.get_origin(kind) is Union else (kind,)


def _table_of(kind):
    """A table type's fields as {name: type}, else the type itself."""
    for member in _members(kind):
        if isinstance(member, type) and issubclass(member, BaseModel):
            return {name: f.annotation for name, f in member.model_fields.items()}
        if dataclasses.is_dataclass(member):
            return typing.get_type_hints(member, include_extras=True)
    return kind


def _fields(kind) -> dict:
    table = _table_of(kind)
    return table if isinstance(table, dict) else {}


def _field_path(data, loc: tuple) -> tuple:
    """pydantic's error location as a path in the data: the names of union members and tags it
    inserts (a fault's kind, 'float' of `float | tuple`) dropped."""
    path: list = []
    for i, part in enumerate(loc):
        last = i == len(loc) - 1
        if isinstance(data, dict) and part in data:
            data = data[part]
        elif isinstance(data, list) and isinstance(part, int) and 0 <= part < len(data):
            data = data[part]
        elif not last:
            continue                                  # a union member's name or a tag
        path.append(part)
    return tuple(path)


def json_schema() -> dict:
    schema = ScenarioFile.model_json_schema()
    _own_defaults_table(schema, "disturbance", "DisturbanceRejection",
                        "[fcc.continuous]'s fields for law = \"disturbance\"; defaults ct_mrac.DISTURBANCE_REJECTION.")
    schema["properties"]["plant"] = {"description": "the model's options", "anyOf": [
        {"title": f"{model} plant", **PLANT_OPTIONS[model].model_json_schema()} for model in MODELS]}
    return schema


def _own_defaults_table(schema: dict, field: str, title: str, description: str) -> None:
    """[fcc.<field>] shares its fields' definition with another sub-table but has its own defaults
    (the property's default): give it a definition of its own, so the schema shows them."""
    defs = schema["$defs"]
    prop = defs["FccTable"]["properties"][field]
    shared = defs[prop["$ref"].rsplit("/", 1)[-1]]
    own = {**shared, "title": title, "description": description, "properties": {
        name: {**sub, "default": prop["default"][name]} for name, sub in shared["properties"].items()}}
    defs[title] = own
    defs["FccTable"]["properties"][field] = {**prop, "$ref": f"#/$defs/{title}"}
