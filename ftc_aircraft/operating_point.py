"""The operating-point file as a typed object: the one hand-over from the simulation side to the
flight side (pure, no I/O beyond reading and writing the file).

The plant's trim tool (`ftc trim`, plant_service.trim) writes it; the FCC and the detector read it.
It holds what a flight-control engineer knows of the aircraft before it flies:

- the trim: state x0 and controlled inputs u0, every input's trim command;
- the nominal sampled model Δx(k+1) = A Δx(k) + B Δu(k), Δy = C Δx at the sampling period T
  (dissertation §7.1), with B's column for every plant input (`B_by_input`) and, for a model
  whose air data measure the wind, the body wind's columns (ftc_aircraft.air_data.WIND_INPUTS);
- the design information of that model (relative degrees, the signs of Kp's leading minors, the
  surface limits: assumptions (A3)-(A4) of §7.1);
- the nominal servos (`ServoDescription`, None on a model without servos);
- the scheduled operating-point changes, each with its trim and linearisation (§11.4.2 case III);
- one sampled model per damage case the plant knows, at the same healthy trim (`DamageModel`):
  the hypotheses of the detector's damage front (detector_service/hypothesis_bank.py).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ftc_bus.errors import ConfigError
from ftc_bus.files import read_json_object

SPEED_STATES = ("u_b_ftps", "v_b_ftps", "w_b_ftps")


class OperatingPointError(ConfigError):
    pass


@dataclass(frozen=True)
class DesignInfo:
    """The design information of the nominal sampled model (§7.1 (A3)-(A4))."""

    interactor: str                                   # "diag{z + a_i}"
    relative_degrees: tuple[int, ...]
    kp_leading_minor_signs: tuple[int, ...]           # sign Δi of Kp's leading principal minors
    surface_limits_deg: dict[str, tuple[float, float]] = field(default_factory=dict)   # per input [lower, upper]


@dataclass(frozen=True)
class ServoDescription:
    """The aircraft's nominal servos, as designed (the plant may fly perturbed ones): a first-order
    servo per surface (bandwidth, rate and position limits) and the three loop delays. `ideal`:
    the surfaces follow the command at once (the dissertation's linearisation)."""

    ideal: bool
    surfaces: tuple[str, ...]
    freq_hz: tuple[float, ...]
    rate_limit_degps: tuple[float, ...]
    pos_min_deg: tuple[float, ...]
    pos_max_deg: tuple[float, ...]
    uplink_command_delay_s: float
    actuator_output_delay_s: float
    downlink_sensor_delay_s: float


@dataclass(frozen=True, eq=False)
class DamageModel:
    """A damage case's sampled model at the healthy trim, Δx(k+1) = A Δx(k) + B Δu(k) + f
    ("discretise, then linearise" (7.2.7)-(7.2.9) of the damaged plant at the undamaged trim: what
    the aircraft does in the first seconds after the damage, before anything re-trims)."""

    case: int
    name: str
    A: np.ndarray
    B_by_input: dict[str, np.ndarray]
    f: np.ndarray

    def to_dict(self) -> dict:
        return {"case": self.case, "name": self.name, "A": self.A.tolist(),
                "B_by_input": {k: v.tolist() for k, v in self.B_by_input.items()}, "f": self.f.tolist()}

    @classmethod
    def from_dict(cls, raw: dict) -> DamageModel:
        return cls(int(raw["case"]), str(raw["name"]), np.array(raw["A"], dtype=float),
                   {k: np.array(v, dtype=float) for k, v in raw["B_by_input"].items()}, np.array(raw["f"], dtype=float))


@dataclass(frozen=True, eq=False)
class TrimChange:
    """A scheduled operating-point change: from at_s the trim moves over ramp_s to the one at
    eas_kts (x0, trim command), where the sampled model is (A, B_by_input)."""

    at_s: float
    ramp_s: float
    eas_kts: float
    x0: np.ndarray
    trim_command: dict[str, float]
    A: np.ndarray | None = None
    B_by_input: dict[str, np.ndarray] | None = None
    f0: np.ndarray | None = None
    damage_models: tuple[DamageModel, ...] = ()


@dataclass(frozen=True, eq=False)
class OperatingPoint:
    model: str                                        # the plant model it was trimmed on
    period_s: float                                   # T [s]
    state_names: tuple[str, ...]
    x0: np.ndarray                                    # trim state (absolute, state_names order)
    input_names: tuple[str, ...]                      # the controlled inputs, columns of B
    u0: np.ndarray                                    # their trim values
    output_names: tuple[str, ...]
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    B_by_input: dict[str, np.ndarray]                 # every plant input's column of B
    design: DesignInfo
    trim_command: dict[str, float] = field(default_factory=dict)   # every plant input at trim
    airspeed_kts_eas: float | None = None
    altitude_ft: float | None = None
    gamma_deg: float | None = None
    f0: np.ndarray | None = None                      # the sampled model's offset at trim
    source: str = ""
    servos: ServoDescription | None = None
    schedule: tuple[TrimChange, ...] = ()
    damage_models: tuple[DamageModel, ...] = ()

    def input_columns(self, names, B_by_input: dict | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(B restricted to the named inputs, their trim values u0); inputs not in u0 take the trim
        command. B_by_input: the columns of another linearisation (a scheduled change's).
        ValueError names an input the operating point does not have."""
        names = list(names)
        by_input = self.B_by_input if B_by_input is None else B_by_input
        unknown = [n for n in names if n not in by_input]
        if unknown or len(set(names)) != len(names):
            raise ValueError(f"inputs {names} must be distinct plant inputs of the operating point, {sorted(by_input)}")
        u0 = {**self.trim_command, **dict(zip(self.input_names, self.u0.tolist()))}
        return np.column_stack([by_input[n] for n in names]), np.array([u0.get(n, 0.0) for n in names])

    def airspeed_ftps(self, x0: np.ndarray | None = None) -> float:
        """‖(u, v, w)‖ of x0 (default: the trim's) [ft/s]."""
        x0 = self.x0 if x0 is None else x0
        return float(np.linalg.norm([x0[self.state_names.index(n)] for n in SPEED_STATES]))

    @classmethod
    def from_dict(cls, raw: dict, where: str = "operating point") -> OperatingPoint:
        """From the file's JSON object; OperatingPointError names what is missing or inconsistent."""
        for key in ("period_s", "x0", "u0", "A", "B", "C", "input_names", "state_names", "design"):
            if key not in raw:
                raise OperatingPointError(f"{where}: field {key!r} missing")
        try:
            arrays = {k: np.array(raw[k], dtype=float) for k in ("x0", "u0", "A", "B", "C")}
        except (TypeError, ValueError) as exc:
            raise OperatingPointError(f"{where}: x0, u0, A, B, C must be numbers: {exc}") from None
        n, m = arrays["x0"].size, arrays["u0"].size
        if (arrays["A"].shape != (n, n) or arrays["B"].shape != (n, m) or arrays["C"].ndim != 2
                or arrays["C"].shape[1] != n):
            raise OperatingPointError(f"{where}: A, B, C shapes do not match x0 ({n}) and u0 ({m})")
        if not all(np.isfinite(a).all() for a in arrays.values()):
            raise OperatingPointError(f"{where}: non-finite numbers")
        input_names = tuple(raw["input_names"])
        by_input = raw.get("B_by_input") or dict(zip(input_names, arrays["B"].T.tolist()))
        d = raw["design"]
        try:
            design = DesignInfo(d["interactor"], tuple(d["relative_degrees"]), tuple(d["kp_leading_minor_signs"]),
                                {k: tuple(v) for k, v in d.get("surface_limits_deg", {}).items()})
            servos = None
            if raw.get("servos"):
                fields: dict = {k: tuple(v) if isinstance(v, list) else v for k, v in raw["servos"].items()}
                servos = ServoDescription(**fields)
        except (KeyError, TypeError) as exc:
            raise OperatingPointError(f"{where}: design or servos: {exc}") from None
        try:
            return cls._build(raw, where, arrays, input_names, by_input, design, servos)
        except (KeyError, TypeError, ValueError, AttributeError) as exc:    # B_by_input, trim_command, schedule
            raise OperatingPointError(f"{where}: {type(exc).__name__}: {exc}") from None

    @classmethod
    def _build(cls, raw: dict, where: str, arrays: dict, input_names: tuple, by_input: dict, design: DesignInfo,
               servos: ServoDescription | None) -> OperatingPoint:
        schedule = tuple(_trim_change(c) for c in raw.get("schedule", ()))
        if any(c.x0.shape != arrays["x0"].shape for c in schedule):
            raise ValueError("a schedule entry's x0 does not match x0")
        damage_models = _damage_models(raw.get("damage_models", ()), arrays["A"].shape)
        return cls(model=raw.get("model", ""), period_s=float(raw["period_s"]), state_names=tuple(raw["state_names"]),
                   x0=arrays["x0"], input_names=input_names, u0=arrays["u0"],
                   output_names=tuple(raw.get("output_names", ())), A=arrays["A"], B=arrays["B"], C=arrays["C"],
                   B_by_input={k: np.array(v, dtype=float) for k, v in by_input.items()}, design=design,
                   trim_command=dict(raw.get("trim_command", {})), airspeed_kts_eas=raw.get("airspeed_kts_eas"),
                   altitude_ft=raw.get("altitude_ft"), gamma_deg=raw.get("gamma_deg"),
                   f0=None if raw.get("f0") is None else np.array(raw["f0"], dtype=float),
                   source=raw.get("source", ""), servos=servos, schedule=schedule, damage_models=damage_models)

    def to_dict(self) -> dict:
        """The file's JSON object (from_dict's inverse)."""
        out = {"model": self.model, "period_s": self.period_s, "airspeed_kts_eas": self.airspeed_kts_eas,
               "altitude_ft": self.altitude_ft, "gamma_deg": self.gamma_deg, "state_names": list(self.state_names),
               "x0": self.x0.tolist(), "input_names": list(self.input_names), "u0": self.u0.tolist(),
               "trim_command": dict(self.trim_command), "output_names": list(self.output_names),
               "C": self.C.tolist(), "A": self.A.tolist(), "B": self.B.tolist(),
               "f0": None if self.f0 is None else self.f0.tolist(),
               "B_by_input": {k: v.tolist() for k, v in self.B_by_input.items()}, "source": self.source,
               "design": {"interactor": self.design.interactor, "relative_degrees": list(self.design.relative_degrees),
                          "kp_leading_minor_signs": list(self.design.kp_leading_minor_signs),
                          "surface_limits_deg": {k: list(v) for k, v in self.design.surface_limits_deg.items()}},
               "servos": None if self.servos is None else {
                   k: list(v) if isinstance(v, tuple) else v for k, v in vars(self.servos).items()}}
        if self.damage_models:
            out["damage_models"] = [d.to_dict() for d in self.damage_models]
        if self.schedule:
            out["schedule"] = [{"at_s": c.at_s, "ramp_s": c.ramp_s, "eas_kts": c.eas_kts, "x0": c.x0.tolist(),
                                "trim_command": dict(c.trim_command), "state_names": list(self.state_names),
                                "A": None if c.A is None else c.A.tolist(),
                                "B_by_input": None if c.B_by_input is None
                                else {k: v.tolist() for k, v in c.B_by_input.items()},
                                "f0": None if c.f0 is None else c.f0.tolist(),
                                "damage_models": [d.to_dict() for d in c.damage_models]}
                               for c in self.schedule]
        return out

    def write(self, path: str | Path) -> None:
        Path(path).write_text(json.dumps(self.to_dict(), indent=1))


def _trim_change(raw: dict) -> TrimChange:
    return TrimChange(float(raw["at_s"]), float(raw["ramp_s"]), float(raw["eas_kts"]), np.array(raw["x0"], dtype=float),
                      dict(raw["trim_command"]), None if raw.get("A") is None else np.array(raw["A"], dtype=float),
                      None if raw.get("B_by_input") is None
                      else {k: np.array(v, dtype=float) for k, v in raw["B_by_input"].items()},
                      None if raw.get("f0") is None else np.array(raw["f0"], dtype=float),
                      tuple(DamageModel.from_dict(d) for d in raw.get("damage_models", ())))


def _damage_models(raw, shape: tuple) -> tuple[DamageModel, ...]:
    """The file's damage models, each checked against A's shape and for finite numbers."""
    models = tuple(DamageModel.from_dict(d) for d in raw)
    for d in models:
        arrays = [d.A, d.f, *d.B_by_input.values()]
        if d.A.shape != shape or d.f.shape != shape[:1] or any(b.shape != shape[:1] for b in d.B_by_input.values()):
            raise ValueError(f"damage model {d.case} ({d.name}): shapes do not match A {shape}")
        if not all(np.isfinite(a).all() for a in arrays):
            raise ValueError(f"damage model {d.case} ({d.name}): non-finite numbers")
    return models


def read(path: str | Path) -> OperatingPoint:
    """Load and check an operating-point file; OperatingPointError names what is wrong."""
    raw = read_json_object(path, OperatingPointError, "operating point")
    return OperatingPoint.from_dict(raw, f"operating point {path}")


class OperatingSchedule:
    """Where the trim is at time t (pure): the operating point's own until the first change, then a
    linear move over each change's ramp to the next trim (§11.4.2 case III: 90 kt to 100 kt)."""

    def __init__(self, op: OperatingPoint):
        self._points = [(0.0, 0.0, op.x0.copy(), dict(op.trim_command))]
        for c in op.schedule:
            self._points.append((c.at_s, c.ramp_s, c.x0.copy(), dict(c.trim_command)))
        self._speed = [op.state_names.index(n) for n in SPEED_STATES]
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
