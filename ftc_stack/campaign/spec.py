"""Campaign files (TOML): defaults, a list of scenarios, and what each must achieve.

    [campaign]    name, description, parallel (scenarios at once; default: CPU cores),
                  controllers (default ["adaptive"]; "fixed" = the nominal matching gains held;
                  "continuous" = the chapter-3/4 continuous-time law, fcc.law = "continuous";
                  "output" = chapter 5's output-feedback form of it, fcc.continuous.feedback = "output";
                  "sensor" = the chapter-6 sensor-compensating law, fcc.law = "sensor";
                  "piecewise" = chapter 10's per-operating-point law, fcc.law = "piecewise";
                  "disturbance" = chapter 9's disturbance-rejecting law, fcc.law = "disturbance";
                  "inverse" = chapter 8's adaptive-inverse law, fcc.law = "inverse")
    [defaults]    any scenario field, flattened: model, period_s, duration_s, seed, and the tables
                  plant, reference, fcc, detector, sensors, lockstep, faults (array), expect
    [[scenarios]] name (unique), description, controllers, and overrides of any default; tables are
                  merged key by key, except `reference` (one profile: a scenario's replaces the
                  default's whole); arrays (faults) replace the default's

Scenario fields are those of a scenario file (ftc_stack.scenario); the runner sets vehicle_id and
flies every scenario in lockstep. Expectations ([defaults.expect], [scenarios.expect], and for one
controller only [scenarios.expect.adaptive] / [scenarios.expect.fixed]) are listed in
EXPECTATIONS. Every error names the file, the line and the field.
"""

from __future__ import annotations

import copy
import functools
import json
import os
import tomllib
from dataclasses import dataclass
from pathlib import Path

from ftc_bus.errors import ConfigError
from ftc_stack import scenario as scenario_mod
from ftc_stack import toml_lines
from ftc_stack.campaign import injection
from ftc_stack.schema import dotted

CONTROLLERS = ("adaptive", "fixed", "continuous", "output", "sensor", "piecewise", "disturbance", "inverse")
# name -> (type, what it asks)
EXPECTATIONS = {
    "finished": (bool, "the run flew every sample (no abort)"),
    "no_false_alarm": (bool, "no detector alert before the first fault onset (none at all without faults)"),
    "no_alarm": (bool, "no detector alert during the whole run"),
    "detected_within_s": (float, "a detector alert within this many seconds of the first fault onset"),
    "isolated": (str, "the first detector alert after the onset that isolates (not UNISOLATED: that one "
                      "says a fault is certain, not which; without one the first alert, KIND/UNISOLATED) "
                      "names this fault kind (DAMAGE, ACTUATOR, SENSOR, ...), optionally with a component and the "
                      "isolated pattern: \"ACTUATOR/ELLOB\", "
                      "\"ACTUATOR/RUDU/LOCK_IN_PLACE\""),
    "each_fault_isolated": (list, "per fault in onset order, [label, seconds]: the first detector alert after "
                                  "that fault's onset that names something new (not a fault already "
                                  "expected before it, not a less specific label of this one) names this one "
                                  "(as `isolated`), within that many seconds of its onset: "
                                  "[[\"DAMAGE/aileron/CASE_4\", 5.0], [\"SENSOR/p_radps/SENSOR_BIAS\", 20.0]]"),
    "tracking_rms_deg": (float, "RMS of each output's tracking error over the run <= this (deg)"),
    "tracking_rms_after_fault_deg": (float, "RMS of each output's tracking error from the first onset <= this (deg)"),
    "max_tracking_error_deg": (float, "peak |tracking error| of each output <= this (deg)"),
    "surfaces_within_limits": (bool, "no surface command reached its position limit"),
    "max_surface_deg": (float, "peak |surface deflection from trim| <= this (deg)"),
    "max_bank_deg": (float, "peak |φ| <= this (deg)"),
    "tracking_rms_last_60s_deg": (float, "RMS of each output's tracking error over the last 60 s <= this (deg)"),
    "max_command_tv_per_s": (float, "total variation per second of each surface command <= this (deg/s): "
                                    "no sustained ringing"),
    "airspeed_within_kts": (float, "|airspeed − trim airspeed| <= this throughout (kt)"),
}
SCENARIO_FIELDS = {"model", "period_s", "duration_s", "seed"}
TABLES = {"plant", "reference", "fcc", "detector", "sensors", "lockstep", "faults", "operating_points", "expect"}
ENTRY_FIELDS = {"name", "description", "controllers"}


class CampaignError(ConfigError):
    pass


@dataclass(frozen=True)
class Expectation:
    name: str
    value: object


@dataclass(frozen=True)
class CampaignScenario:
    index: int                      # position in the campaign (flown in this order, reported so)
    name: str                       # unique: "<entry name>" or "<entry name> [<controller>]"
    entry: str                      # the [[scenarios]] name
    controller: str
    description: str
    tables: dict                    # scenario-file tables, faults included (vehicle_id set by the runner)
    scenario: scenario_mod.Scenario
    expectations: tuple[Expectation, ...]


@dataclass(frozen=True)
class Campaign:
    name: str
    description: str
    path: str
    parallel: int
    scenarios: tuple[CampaignScenario, ...]


def _has(table, path: tuple) -> bool:
    for p in path:
        if isinstance(p, int):
            if not isinstance(table, list) or p >= len(table):
                return False
        elif not isinstance(table, dict) or p not in table:
            return False
        table = table[p]
    return True


REPLACED_TABLES = {"reference"}      # a reference profile is one thing: never a mix of two


def _merge(base: dict, over: dict) -> dict:
    """`over` on top of `base`: tables merged key by key (but REPLACED_TABLES and arrays replaced)."""
    out = copy.deepcopy(base)
    for key, value in over.items():
        mergeable = isinstance(value, dict) and isinstance(out.get(key), dict) and key not in REPLACED_TABLES
        out[key] = _merge(out[key], value) if mergeable else copy.deepcopy(value)
    return out


class _Locator:
    """Turns a problem at a path of the campaign's tables into 'file:line: path: problem'."""

    def __init__(self, path: str, text: str):
        self.path = path
        self.lines = toml_lines.key_lines(text)

    def error(self, field: tuple, problem: str) -> CampaignError:
        line = toml_lines.line_of(self.lines, field)
        where = f"{self.path}:{line}" if line else self.path
        return CampaignError(f"{where}: {dotted(field)}: {problem}" if field else f"{where}: {problem}")


def _expectations(table, where: tuple, loc: _Locator, controller: str) -> tuple[Expectation, ...]:
    """The expectations for one controller: the common ones, then its own sub-table
    ([scenarios.expect.adaptive] / [scenarios.expect.fixed]) on top."""
    if not isinstance(table, dict):
        raise loc.error(where, "expected a table of expectations")
    own = table.get(controller, {})
    if not isinstance(own, dict):
        raise loc.error(where + (controller,), "expected a table of expectations for this controller")
    values = {k: (where + (k,), v) for k, v in table.items() if k not in CONTROLLERS}
    values.update({k: (where + (controller, k), v) for k, v in own.items()})
    out = []
    for name, (field, value) in values.items():
        if name not in EXPECTATIONS:
            raise loc.error(field, f"unknown expectation; known: {sorted(EXPECTATIONS)} "
                                   f"(and per-controller tables {list(CONTROLLERS)})")
        kind = EXPECTATIONS[name][0]
        if kind is list:
            out.append(Expectation(name, _labelled_delays(value, field, loc)))
            continue
        if kind is float and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)
        if not isinstance(value, kind) or (kind is float and not value >= 0):
            raise loc.error(field, f"expected {kind.__name__}" + (" >= 0" if kind is float else "")
                            + f", got {value!r}")
        out.append(Expectation(name, value))
    return tuple(out)


def _labelled_delays(value, field: tuple, loc: _Locator) -> tuple[tuple[str, float], ...]:
    """[[label, seconds], ...] checked: each a non-empty string and a number >= 0."""
    if not isinstance(value, list) or not value:
        raise loc.error(field, f"expected a list of [label, seconds] pairs, got {value!r}")
    out = []
    for pair in value:
        if not (isinstance(pair, list) and len(pair) == 2 and isinstance(pair[0], str) and pair[0]
                and isinstance(pair[1], (int, float)) and not isinstance(pair[1], bool) and pair[1] >= 0):
            raise loc.error(field, f"expected [label, seconds >= 0], got {pair!r}")
        out.append((pair[0], float(pair[1])))
    return tuple(out)


def _scenario_tables(merged: dict, name: str) -> dict:
    """Campaign fields (flattened) -> scenario-file tables."""
    tables = {k: v for k, v in merged.items() if k in TABLES - {"expect"}}
    tables["scenario"] = {"name": name, **{k: merged[k] for k in SCENARIO_FIELDS if k in merged}}
    return tables


def parse(text: str, path: str = "<campaign>") -> Campaign:
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:   # its message names the line and column
        raise CampaignError(f"{path}: {exc}") from exc
    loc = _Locator(path, text)
    unknown = set(raw) - {"campaign", "defaults", "scenarios"}
    if unknown:
        raise loc.error((sorted(unknown)[0],), "unknown table; known: campaign, defaults, scenarios")
    head = raw.get("campaign", {})
    if not isinstance(head, dict) or set(head) - {"name", "description", "parallel", "controllers"}:
        raise loc.error(("campaign",), "expected a table with name, description, parallel, controllers")
    name = head.get("name", Path(path).stem)
    parallel = head.get("parallel", os.cpu_count() or 1)
    if not isinstance(parallel, int) or isinstance(parallel, bool) or parallel < 1:
        raise loc.error(("campaign", "parallel"), f"expected an integer >= 1, got {parallel!r}")
    default_controllers = head.get("controllers", ["adaptive"])
    _check_controllers(default_controllers, ("campaign", "controllers"), loc)
    defaults = raw.get("defaults", {})
    _check_fields(defaults, ("defaults",), loc, allow_entry=False)
    entries = raw.get("scenarios")
    if not isinstance(entries, list) or not entries:
        raise loc.error(("scenarios",), "a campaign needs at least one [[scenarios]] entry")
    scenarios, names = [], set()
    for i, entry in enumerate(entries):
        where = ("scenarios", i)
        _check_fields(entry, where, loc, allow_entry=True)
        if not isinstance(entry.get("name"), str) or not entry["name"]:
            raise loc.error(where + ("name",), "every scenario needs a name (a non-empty string)")
        if entry["name"] in names:
            raise loc.error(where + ("name",), f"duplicate scenario name {entry['name']!r}")
        names.add(entry["name"])
        controllers = entry.get("controllers", default_controllers)
        _check_controllers(controllers, where + ("controllers",), loc)
        merged = _merge(defaults, {k: v for k, v in entry.items() if k not in ENTRY_FIELDS})
        expect_where = where + ("expect",) if "expect" in entry else ("defaults", "expect")
        for controller in controllers:
            expectations = _expectations(merged.get("expect", {}), expect_where, loc, controller)
            label = entry["name"] if len(controllers) == 1 else f"{entry['name']} [{controller}]"
            tables = _scenario_tables(merged, label)
            if controller == "fixed":
                tables["fcc"] = {**tables.get("fcc", {}), "adapt": False, "init_fraction": 1.0}
            elif controller in ("continuous", "sensor", "piecewise", "disturbance", "inverse"):
                tables["fcc"] = {**tables.get("fcc", {}), "law": controller}
            elif controller == "output":
                fcc = tables.get("fcc", {})
                tables["fcc"] = {**fcc, "law": "continuous",
                                 "continuous": {**fcc.get("continuous", {}), "feedback": "output"}}
            sc = _validate(tables, entry, defaults, where, loc)
            scenarios.append(CampaignScenario(len(scenarios), label, entry["name"], controller,
                                              str(entry.get("description", "")), tables, sc, expectations))
    if len(scenarios) > 254:
        raise loc.error(("scenarios",), f"{len(scenarios)} scenarios: at most 254 (one MAVLink system id each)")
    return Campaign(str(name), str(head.get("description", "")), path, parallel, tuple(scenarios))


def _check_controllers(value, where: tuple, loc: _Locator) -> None:
    if not (isinstance(value, list) and value and all(c in CONTROLLERS for c in value)
            and len(set(value)) == len(value)):
        raise loc.error(where, f"expected a list of distinct controllers from {list(CONTROLLERS)}, got {value!r}")


def _check_fields(table, where: tuple, loc: _Locator, allow_entry: bool) -> None:
    if not isinstance(table, dict):
        raise loc.error(where, "expected a table")
    known = SCENARIO_FIELDS | TABLES | (ENTRY_FIELDS if allow_entry else set())
    for key in table:
        if key not in known:
            hint = " (the runner assigns it)" if key in ("vehicle_id", "clock") else ""
            raise loc.error(where + (key,), f"unknown field{hint}; known: {sorted(known)}")


@functools.lru_cache(maxsize=16)
def _model(model: str, period_s: float, plant_json: str):
    from plant_service import trim
    return trim.build_model(model, period_s, **json.loads(plant_json))


def check_model(sc: scenario_mod.Scenario):
    """A plant model of the scenario's kind to check faults against (surfaces, damage cases, air
    data): built once per kind, not per scenario."""
    return _model(sc.model, sc.period_s, json.dumps(sc.plant, sort_keys=True))     # hashable, nested tables too


def _validate(tables: dict, entry: dict, defaults: dict, where: tuple, loc: _Locator) -> scenario_mod.Scenario:
    """The scenario these tables describe, with its faults checked against the model; errors are
    traced back to the campaign line that set the offending field (the entry's, else the default)."""
    from plant_service import trim

    try:
        sc = scenario_mod.from_tables(tables, loc.path)
        model = check_model(sc)                     # trims: an impossible operating point fails here
        trim.fault_manager_for(sc.plant_config(), model)
        injection.schedule(sc, model)               # every fault must have a bus command
        sc.preflight(model)                         # the FCC and the detector accept their settings
    except scenario_mod.ScenarioError as exc:
        field = exc.field[1:] if exc.field[:1] == ("scenario",) else exc.field     # flattened in a campaign
        source = where + field if _has(entry, field) or not _has(defaults, field) else ("defaults",) + field
        raise loc.error(source, exc.problem) from exc
    except ValueError as exc:        # fault_commands.Unsupported, a model's own refusal of a fault
        raise loc.error(where + ("faults",), str(exc)) from exc
    return sc


def load(path: str | Path) -> Campaign:
    try:
        text = Path(path).read_text()
    except OSError as exc:
        raise CampaignError(f"cannot read campaign {path}: {exc}") from exc
    return parse(text, str(path))
