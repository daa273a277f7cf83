"""The alert monitor: a terminal table of the alert history for operators without a display.

    ftc alerts [--db runs/alerts.sqlite] [--all] [--watch 1]   the table (active conditions, or all)
    ftc alerts --ack 3 --by "J. Doe"                            acknowledge condition 3
    ftc alerts --export history.csv                             the history as CSV or JSON

Columns: condition id, vehicle, severity, fault (kind/pattern), component, source, first seen and
last seen (sim time, s), state, acknowledged (by whom), text.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

from ftc_bus import dialect
from ftc_bus.messages import component_name
from ground_station.alert_history import AlertHistory

SEVERITIES = dialect.enum_names("MAV_SEVERITY")
KINDS = dialect.enum_names("FTC_FAULT_KIND")
PATTERNS = dialect.enum_names("FTC_FAULT_PATTERN")
HEADER = ("id", "vehicle", "severity", "fault", "component", "source", "first_s", "last_s", "state", "ack", "text")
DEFAULT_DB = "runs/alerts.sqlite"


def rows(conditions: list[dict]) -> list[tuple[str, ...]]:
    out = []
    for c in conditions:
        kind = KINDS.get(c["kind"], str(c["kind"]))
        fault = kind + (f"/{PATTERNS.get(c['pattern'], c['pattern'])}" if c["pattern"] else "")
        ack = "" if c["acknowledged_wall"] is None else f"yes ({c['acknowledged_by']})"
        out.append((str(c["id"]), str(c["vehicle_id"]), SEVERITIES.get(c["severity"], str(c["severity"])), fault,
                    component_name(kind, c["component"]), c["source"], f"{c['first_seen_s']:.2f}",
                    f"{c['last_seen_s']:.2f}", c["state"], ack, c["text"]))
    return out


def table(conditions: list[dict]) -> str:
    body = rows(conditions)
    widths = [max([len(h)] + [len(r[i]) for r in body]) for i, h in enumerate(HEADER)]
    line = lambda cells: "  ".join(c.ljust(w) for c, w in zip(cells, widths)).rstrip()  # noqa: E731
    return "\n".join([line(HEADER), line(["-" * w for w in widths])] + [line(r) for r in body])


def main(args) -> int:
    if not Path(args.db).exists():
        print(f"ftc alerts: no alert history at {args.db} (the ground station writes it: --alert-db)", file=sys.stderr)
        return 2
    history = AlertHistory(args.db)
    try:
        if args.ack is not None:
            if not history.acknowledge(args.ack, args.by):
                print(f"ftc alerts: condition {args.ack} does not exist or is already acknowledged", file=sys.stderr)
                return 1
            print(f"condition {args.ack} acknowledged by {args.by}")
            return 0
        if args.export:
            try:
                n = history.export(args.export)
            except ValueError as exc:
                print(f"ftc alerts: {exc}", file=sys.stderr)
                return 2
            print(f"{n} conditions written to {args.export}")
            return 0
        while True:
            text = table(history.conditions(active_only=not args.all))
            if not args.watch:
                print(text)
                return 0
            print("\x1b[2J\x1b[H" + time.strftime("%H:%M:%S ") + args.db + "\n" + text, flush=True)
            time.sleep(args.watch)
    except KeyboardInterrupt:
        return 0
    finally:
        history.close()
