"""`ftc`: the stack's command line.

Exit codes: 0 done, 2 a configuration the stack refuses (ftc_bus.errors.ConfigError: a scenario,
campaign, bus config, key or operating-point file, a bad argument; its message printed), 1 an
internal failure (the traceback printed) or, for `check` and `campaign`, a condition or an
expectation not met; 130 interrupted."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ftc_bus.errors import ConfigError
from ftc_stack import scenario as scenario_mod


def _service_parser(sub, name: str, help_text: str, needs_op: bool = False):
    p = sub.add_parser(name, help=help_text)
    p.add_argument("--scenario", default=str(scenario_mod.DEFAULT_SCENARIO), help="scenario TOML file")
    p.add_argument("--bus-config", default=None, help="bus config JSON (default: embedded loopback)")
    p.add_argument("--log-level", default="info")
    p.add_argument("--signing-key", default=None, help="MAVLink 2 signing key file (default: $FTC_SIGNING_KEY_FILE; "
                                                       "none: commands are not signed or checked)")
    if needs_op:
        p.add_argument("--operating-point", required=True, help="operating-point JSON from `ftc trim`")
    return p


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="ftc", description="Adaptive fault-tolerant flight stack (NASA GTM).")
    sub = parser.add_subparsers(dest="command", required=True)

    up = sub.add_parser("up", help="start the four services as processes and fly a scenario")
    up.add_argument("--scenario", default=str(scenario_mod.DEFAULT_SCENARIO))
    up.add_argument("--out", default=None, help="run folder (default runs/<time>)")
    up.add_argument("--vehicle", action="append", default=[], metavar="SCENARIO",
                    help="fly one more vehicle with this scenario on the same bus, one ground station for all "
                         "(repeatable; each scenario its own vehicle_id)")
    up.add_argument("--signing-key", default=None, help="sign every command with this key file, and have the "
                                                        "plant and the FCC accept only commands signed with it")
    up.add_argument("--viewer", nargs="?", const="spawn", default="record", choices=("record", "spawn", "web"),
                    help="also show the flight live: spawn the native viewer (--viewer) or serve the web viewer "
                         "(--viewer web); the .rrd is written in every mode")

    camp = sub.add_parser("campaign", help="scripted fault campaigns")
    camp_sub = camp.add_subparsers(dest="campaign_command", required=True)
    run = camp_sub.add_parser("run", help="fly every scenario of a campaign file and write the report")
    run.add_argument("file", help="campaign TOML file (see campaigns/example.toml)")
    run.add_argument("--out", default=None, help="report folder (default runs/campaign-<name>-<time>)")
    run.add_argument("--parallel", type=int, default=None, help="scenarios at once (default: the file's, "
                                                                  "else the CPU cores)")
    run.add_argument("--bus-config", default=None, help="fly on an existing bus (JSON bus config for the "
                                                        "runner and every service) instead of its own router")
    run.add_argument("--no-progress", action="store_true", help="no progress bars (one line per scenario)")
    run.add_argument("--dask", default=None, metavar="local:N|tcp://HOST:PORT",
                     help="farm the scenarios out to a Dask distributed cluster: a local one of N worker "
                          "processes, or the scheduler at this address (ftc_stack/campaign/cluster.py)")
    run.add_argument("--signing-key", default=None, help="sign the fault commands (and have the services check "
                                                         "them) with this key file")
    run_all = camp_sub.add_parser("run-all", help="fly every shipped campaign (campaigns/*.toml) one after the "
                                  "other; --publish copies each report into docs/results/campaigns/")
    run_all.add_argument("--only", default=None, help="comma-separated campaign names (default: all)")
    run_all.add_argument("--parallel", type=int, default=None, help="scenarios at once within each campaign")
    run_all.add_argument("--publish", action="store_true", help="copy each report into docs/results/campaigns/ "
                         "and rewrite its index (refused for uncommitted code)")
    check = camp_sub.add_parser("check", help="validate a campaign file and list its scenarios")
    check.add_argument("file")

    _service_parser(sub, "plant", "plant service (clock master)")
    fcc = _service_parser(sub, "fcc", "flight-control computer (discrete-time MRAC)", needs_op=True)
    fcc.add_argument("--checkpoint", default=None, help="save the adaptive state here after every sample")
    fcc.add_argument("--resume", action="store_true", help="start from --checkpoint (a restarted FCC)")
    _service_parser(sub, "detector", "damage detector service", needs_op=True)
    gs = _service_parser(sub, "ground", "ground station (Rerun, alerts)")
    gs.add_argument("--out", default="runs/ground", help="folder for flight.rrd, summary.json, telemetry.npz")
    gs.add_argument("--vehicle", action="append", default=[], metavar="SCENARIO",
                    help="monitor one more vehicle, flying this scenario (repeatable; distinct vehicle ids)")
    gs.add_argument("--viewer", default="record", help="record (flight.rrd only), spawn (native viewer), connect "
                                                       "(to --connect URL) or web (serve the web viewer); all record")
    gs.add_argument("--connect", default=None, help="viewer gRPC URL for --viewer connect")
    gs.add_argument("--web-port", type=int, default=9090, help="HTTP port of the web viewer (--viewer web)")
    gs.add_argument("--grpc-port", type=int, default=9876, help="gRPC port of the viewer (spawn, web)")
    gs.add_argument("--mavlink-bridge", nargs="?", const="127.0.0.1:14550", default=None, metavar="HOST:PORT",
                    help="forward telemetry and alerts to a ground-control station over UDP and its commands "
                         "back onto the bus (default 127.0.0.1:14550, the standard GCS port)")
    gs.add_argument("--bridge-rate", type=float, default=10.0, help="telemetry messages per second to the GCS")
    gs.add_argument("--bridge-bind", default="127.0.0.1", metavar="HOST",
                    help="the only interface the bridge's UDP endpoint listens on (default 127.0.0.1: a GCS on "
                         "this machine; for one elsewhere the interface that reaches it, or 0.0.0.0 for all)")
    gs.add_argument("--alert-db", default=None, help="alert history (SQLite), kept across restarts "
                                                     "(default: alerts.sqlite in --out)")

    alerts = sub.add_parser("alerts", help="the alert history: live table, acknowledge, export")
    alerts.add_argument("--db", default="runs/ground/alerts.sqlite", help="the ground station's --alert-db")
    alerts.add_argument("--all", action="store_true", help="every condition, not only the active ones")
    alerts.add_argument("--watch", type=float, default=0.0, help="redraw every S seconds until Ctrl-C")
    alerts.add_argument("--ack", type=int, default=None, help="acknowledge this condition id")
    alerts.add_argument("--by", default="operator", help="who acknowledges (with --ack)")
    alerts.add_argument("--export", default=None, help="write the history to this .csv or .json file")

    chk = sub.add_parser("check", help="design conditions (A1)-(A4) of the FCC for a scenario's model, "
                                       "nominal and every damage case, or for an operating-point file")
    chk.add_argument("--scenario", default=str(scenario_mod.DEFAULT_SCENARIO))
    chk.add_argument("--operating-point", default=None, help="check this file's nominal model instead")
    chk.add_argument("--actuators", choices=("scenario", "ideal", "realistic"), default="scenario",
                     help="sampled model with or without the servos and loop delays (default: as the scenario flies)")
    chk.add_argument("--outputs", default=None, help="outputs as combinations of states, e.g. "
                                                     "'theta_rad + 0.5*q_radps; psi_rad + 0.5*r_radps' "
                                                     "(default: the scenario's)")
    chk.add_argument("--period", type=float, default=None, help="sample period T [s] (default: the scenario's)")
    chk.add_argument("--inputs", default=None, help="comma-separated plant inputs, e.g. "
                                                    "'elevator_deg,rudder_deg,aileron_deg' (default: the scenario's)")
    chk.add_argument("--interactor", type=int, default=None,
                     help="interactor degree the FCC is built for "
                          "(default: the scenario's fcc.interactor_degree, else 1)")
    chk.add_argument("--models", default=None, help="check the models of a JSON file instead: "
                                                    '{"models": {name: {"A": .., "B": .., "C": ..}}} (first = nominal)')
    chk.add_argument("--save", default=None, help="write the models checked to this JSON file (for --models)")

    rtr = sub.add_parser("router", help="run a deployment's Zenoh router (a Zenoh session in router mode)")
    rtr.add_argument("--config", required=True, help="Zenoh json5 (or bus JSON) config with mode \"router\"")
    hl = sub.add_parser("health", help="exit 0 when a service's liveliness token is on the bus (health checks)")
    hl.add_argument("--service", required=True, help="plant, fcc, detector, ground_station, or router")
    hl.add_argument("--vehicle", type=int, default=1)
    hl.add_argument("--bus-config", default=None, help="bus config to look with (default $FTC_BUS_CONFIG)")
    hl.add_argument("--timeout", type=float, default=2.0)

    keygen = sub.add_parser("keygen", help="write a new MAVLink 2 signing key file (32 random bytes, hex, mode 0600)")
    keygen.add_argument("file")

    trim = sub.add_parser("trim", help="write the operating-point file for a scenario's model and period")
    trim.add_argument("--scenario", default=str(scenario_mod.DEFAULT_SCENARIO))
    trim.add_argument("-o", "--output", required=True)

    lin = sub.add_parser("linearize", help="(A, B, f0) of the scenario's nonlinear model at its trim point")
    lin.add_argument("--scenario", default=str(scenario_mod.DEFAULT_SCENARIO))
    lin.add_argument("--damage", type=int, default=0, help="damage case (0 = healthy)")
    lin.add_argument("--discrete", action="store_true", help="discretise, then linearise at the scenario's T")
    lin.add_argument("--linmodel-settle", type=float, nargs="?", const=0.1, default=0.0, metavar="SECONDS",
                     help="GTM_DesignSim's linmodel procedure, as the dissertation's (A2, B2, f0): linearise after "
                          "SECONDS (default 0.1) of flight with the damage on; f0 = x0 - x(SECONDS)")
    lin.add_argument("-o", "--output", default=None, help="JSON file (default: print)")

    cal = sub.add_parser("calibrate", help="detector scales and thresholds from the scenario's nominal flight "
                                           "(damage and actuator/sensor faults removed; noise and wind kept)")
    cal.add_argument("--scenario", default=str(scenario_mod.DEFAULT_SCENARIO))
    cal.add_argument("--campaign", default="", help="calibrate on this campaign's entry --entry instead of --scenario")
    cal.add_argument("--entry", default="", help="the campaign entry's name, as its report names it")
    cal.add_argument("--duration", type=float, default=None, help="nominal flight length [s] (default: the scenario's)")
    cal.add_argument("--margin", type=float, default=2.0, help="threshold = margin × the quantile of J (default 2)")
    cal.add_argument("--quantile", type=float, default=1.0, help="of J after settling (default 1: the largest)")
    cal.add_argument("--keep-scales", action="store_true", help="calibrate the thresholds on the scenario's scales")
    cal.add_argument("--seeds", default="", help="comma-separated noise/turbulence seeds, one nominal flight each "
                                                 "(default: the scenario's seed)")
    cal.add_argument("--turbulence", default="", help="comma-separated turbulence σ [ft/s]: every seed flown at each "
                                                      "(the damage front's thresholds; default: the scenario's)")

    trade = sub.add_parser("tradeoff", help="the damage front's detection delay against false alarms per hour, "
                                            "over threshold margins and many seeds (a table and a PNG per entry)")
    trade.add_argument("--campaign", default="", help="take the scenarios from this campaign's --entry names")
    trade.add_argument("--entry", action="append", default=[], help="a campaign entry (repeatable)")
    trade.add_argument("--scenario", default="", help="or one scenario file")
    trade.add_argument("--flights", action="append", default=[], metavar="SIGMA:SEEDS",
                       help="nominal flights at turbulence SIGMA [ft/s], one per seed, e.g. 1:8-17 (repeatable)")
    trade.add_argument("--damage-flights", action="append", default=[], metavar="SIGMA:SEEDS",
                       help="every damage case of the operating point per seed, e.g. 1:8-10 (repeatable)")
    trade.add_argument("--duration", type=float, default=1800.0, help="of each nominal flight [s] (default 1800)")
    trade.add_argument("--onset", type=float, default=60.0, help="damage onset in the damage flights [s]")
    trade.add_argument("--after-onset", type=float, default=20.0, help="flown after the onset [s]")
    trade.add_argument("--margins", type=lambda t: [float(v) for v in t.split(",")],
                       default=[0.5, 0.75, 1.0, 1.5, 2.0, 3.0], help="comma-separated multipliers m of h_c")
    trade.add_argument("--dask", default="", help="fly on this Dask cluster (local:N or tcp://HOST:8786) "
                                                  "instead of a local process pool")
    trade.add_argument("--processes", type=int, default=None, help="local pool size (default: the CPUs)")
    trade.add_argument("--out", required=True, help="folder for tradeoff.md and the PNGs")

    sub.add_parser("schema", help="print the scenario file's JSON schema (for editors that check TOML against one)")
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    args.argv = list(sys.argv[1:] if argv is None else argv)      # what a report says made it
    try:
        return _dispatch(args)
    except ConfigError as exc:       # anything else is an internal failure: exit 1 with its traceback
        print(f"ftc {args.command}: {exc}", file=sys.stderr)
        return 2


def _dispatch(args) -> int:
    if args.command == "campaign":
        from ftc_stack.campaign.cli import main as campaign_main
        return campaign_main(args)
    if args.command == "up":
        from ftc_stack.launcher import up
        return up(args)
    if args.command == "linearize":
        return _linearize(args)
    if args.command == "check":
        return _check(args)
    if args.command == "calibrate":
        return _calibrate(args)
    if args.command == "tradeoff":
        return _tradeoff(args)
    if args.command == "schema":
        import json

        from ftc_stack import schema
        print(json.dumps(schema.json_schema(), indent=1))
        return 0
    if args.command == "alerts":
        from ground_station.alert_monitor import main as alerts_main
        return alerts_main(args)
    if args.command in ("router", "health"):
        from ftc_stack import deploy
        return getattr(deploy, args.command)(args)
    if args.command == "keygen":
        from ftc_bus import signing
        try:
            print(f"signing key written to {signing.write_key(args.file)}")
        except OSError as exc:
            print(f"ftc keygen: {exc}", file=sys.stderr)
            return 2
        return 0
    if args.command == "trim":
        from plant_service import trim as trim_mod
        sc = scenario_mod.load(args.scenario)
        op = trim_mod.write(trim_mod.model_for(sc.plant_config()), args.output)   # TrimError: e.g. below stall
        print(f"operating point written to {args.output}: x0 = {[round(v, 5) for v in op.x0.tolist()]}, "
              f"u0 = {[round(v, 4) for v in op.u0.tolist()]} ({', '.join(op.input_names)})")
        return 0
    from ftc_stack.services import run_service
    return run_service({"ground": "ground_station"}.get(args.command, args.command), args)


def _calibrate(args) -> int:
    import dataclasses

    from ftc_stack import calibration
    if args.campaign:
        from ftc_stack.campaign import spec
        entries = {cs.entry: cs.scenario for cs in spec.load(args.campaign).scenarios}
        if args.entry not in entries:
            raise ConfigError(f"--entry: {args.campaign} has no entry {args.entry!r}; it has {sorted(entries)}")
        sc, source = entries[args.entry], f"{args.campaign} entry {args.entry!r}"
    else:
        sc, source = scenario_mod.load(args.scenario), args.scenario
    if args.duration is not None:
        sc = dataclasses.replace(sc, duration_s=args.duration)
    try:
        seeds = tuple(int(v) for v in args.seeds.split(",") if v.strip())
    except ValueError:
        raise ConfigError(f"--seeds: expected comma-separated whole numbers, got {args.seeds!r}") from None
    try:
        turbulence = tuple(float(v) for v in args.turbulence.split(",") if v.strip())
    except ValueError:
        raise ConfigError(f"--turbulence: expected comma-separated numbers [ft/s], got {args.turbulence!r}") from None
    result = calibration.calibrate(sc, args.margin, args.quantile, rescale=not args.keep_scales, seeds=seeds,
                                   turbulence=turbulence)
    flights = f"{len(seeds)} flights (seeds {args.seeds}) of " if seeds else ""
    levels = (f" at turbulence σ = {args.turbulence} ft/s each (the damage front; the others: the first)"
              if turbulence else "")
    print(f"# a detector calibration (ftc_stack/calibrations/<name>.toml) from {flights}{sc.duration_s:g} s "
          f"of nominal flight of {source}{levels} "
          f"(after {sc.detector.damage.settle_s:g} s "
          f"of settling): thresholds = {args.margin:g} x the {args.quantile:g} quantile of J1, J2 "
          f"(damage statistic J1 or CUSUM g max {result.healthy_statistic.max():.4g}, "
          f"J2 max {result.damaged_statistic.max():.4g})")
    print(result.toml(), end="")
    return 0


def _tradeoff(args) -> int:
    import shlex

    from ftc_stack import tradeoff
    if not args.flights or not args.damage_flights:
        raise ConfigError("--flights and --damage-flights are both needed "
                          "(e.g. --flights 1:8-17 --damage-flights 1:8-10)")
    if not args.margins or min(args.margins) <= 0:
        raise ConfigError(f"--margins must be positive, got {args.margins}")
    if args.campaign:
        from ftc_stack.campaign import spec
        known = {cs.entry: cs.scenario for cs in spec.load(args.campaign).scenarios}
        missing = [e for e in args.entry if e not in known]
        if missing or not args.entry:
            raise ConfigError(f"--entry: {args.campaign} has no entry {missing or '(none given)'}; "
                              f"it has {sorted(known)}")
        entries = [(e, known[e]) for e in args.entry]
    elif args.scenario:
        entries = [(args.scenario, scenario_mod.load(args.scenario))]
    else:
        raise ConfigError("give --campaign with --entry, or --scenario")
    text = tradeoff.report(entries, args, shlex.join(["ftc", *args.argv]))
    path = Path(args.out) / "tradeoff.md"
    path.write_text(text.rstrip() + "\n")
    print(text)
    print(f"written: {path}")
    return 0


def _linearize(args) -> int:
    import json

    import numpy as np

    from plant_service import trim as trim_mod
    sc = scenario_mod.load(args.scenario)
    model = trim_mod.model_for(sc.plant_config())
    if not hasattr(model, "linearize"):
        raise ConfigError(f"model {sc.model!r} is already linear: its (A, B) are dissertation (4.4.1)")
    if args.damage and args.damage not in model.damage_cases:
        raise ConfigError(f"--damage {args.damage}: the {sc.model} model's cases are {sorted(model.damage_cases)}")
    result = model.linearize(args.damage, args.discrete, settle_s=args.linmodel_settle)
    if args.output:
        Path(args.output).write_text(json.dumps(result, indent=1))
        print(f"linearization written to {args.output}")
    else:
        with np.printoptions(precision=4, suppress=True, linewidth=160):
            print(f"states {result['state_names']}\ninputs {result['input_names']}")
            for key in ("A", "B", "f0"):
                print(f"{key} =\n{np.array(result[key])}")
    return 0


def _read_models(path: str) -> dict:
    """{name: (A, B, C)} from a models file; ConfigError names what is wrong."""
    import json

    import numpy as np
    try:
        raw = json.loads(Path(path).read_text())["models"]
        models = {name: tuple(np.array(m[k], dtype=float) for k in ("A", "B", "C")) for name, m in raw.items()}
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise ConfigError(f"cannot read models from {path}: {type(exc).__name__}: {exc}") from None
    for name, (A, B, C) in models.items():
        n = A.shape[0] if A.ndim == 2 else -1
        if A.shape != (n, n) or B.ndim != 2 or B.shape[0] != n or C.ndim != 2 or C.shape[1] != n:
            raise ConfigError(f"{path}: model {name!r}: A must be n×n, B n×m and C p×n")
        if not all(np.isfinite(M).all() for M in (A, B, C)):
            raise ConfigError(f"{path}: model {name!r}: non-finite numbers")
    if not models:
        raise ConfigError(f"{path}: no models")
    return models


def _check(args) -> int:
    """Print the (A1)-(A4) table; exit 0 when every model satisfies them, 1 when one does not."""
    import dataclasses
    import json


    from ftc_aircraft import conditions, operating_point
    if args.operating_point:
        op = operating_point.read(args.operating_point)
        models = {"nominal": (op.A, op.B, op.C)}
        label = f"operating point {args.operating_point}"
    elif args.models:
        models = _read_models(args.models)
        label = f"models of {args.models}"
    else:
        sc = scenario_mod.load(args.scenario)
        if args.period is not None:
            sc = dataclasses.replace(sc, period_s=args.period)
        realistic = {"scenario": None, "ideal": False, "realistic": True}[args.actuators]
        inputs = tuple(n.strip() for n in args.inputs.split(",")) if args.inputs else None
        models = sc.design_models(realistic, args.outputs, inputs)
        if args.interactor is None:
            args.interactor = sc.fcc.interactor_degree
        label = (f"{args.scenario}, T = {sc.period_s} s, actuators {args.actuators}, "
                 f"outputs {args.outputs or 'of the scenario'}, interactor degree {args.interactor}")
    if args.save:
        Path(args.save).write_text(json.dumps({"models": {name: {"A": A.tolist(), "B": B.tolist(), "C": C.tolist()}
                                                          for name, (A, B, C) in models.items()}}))
    args.interactor = args.interactor or 1
    reports, cross = conditions.check_cases(models, args.interactor)
    print(f"Design conditions of the §7.3 MRAC: {label}\n")
    print(conditions.table(reports))
    for r in reports:
        for problem in r.problems:
            print(f"  {r.name}: {problem}")
    for problem in cross:
        print(f"  {problem}")
    return 0 if all(r.ok for r in reports) and not cross else 1


if __name__ == "__main__":
    sys.exit(main())
