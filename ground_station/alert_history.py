"""Alert history: every alert received and every acknowledgement, persisted in SQLite.

An *event* is one FTC_ALERT as it arrived. A *condition* is what the operator tracks: what one
source reports about one component of one vehicle, from its first RAISED to its CLEARED. A source
states one condition per component at a time, so
- RAISED with the kind and pattern of the open condition of (vehicle, source, component): the same
  condition seen again (last seen, text, severity updated);
- RAISED with another kind or pattern: the open one is closed as `superseded`, a new one opens;
- CLEARED: the open condition of (vehicle, source, component) is closed as `cleared` (a CLEARED
  with nothing open is recorded as an event only).
Acknowledging a condition stores who and when (wall clock); a condition raised again after it
cleared is a new one, not acknowledged. Sim times in s (the bus's time_usec / 1e6), wall times as
Unix seconds.

Writes are committed as they come, so a ground station that is killed loses nothing it
acknowledged to the bus; a restarted one opens the same file and shows the history. Several
readers (`ftc alerts`) may open the file while the ground station writes (WAL journal).
"""

from __future__ import annotations

import csv
import json
import math
import sqlite3
import time
from pathlib import Path

SCHEMA = """
CREATE TABLE IF NOT EXISTS conditions (
    id INTEGER PRIMARY KEY, vehicle_id INTEGER NOT NULL, source TEXT NOT NULL, component INTEGER NOT NULL,
    kind INTEGER NOT NULL, pattern INTEGER NOT NULL, severity INTEGER NOT NULL, text TEXT NOT NULL,
    onset_s REAL, first_seen_s REAL NOT NULL, last_seen_s REAL NOT NULL,
    first_seen_wall REAL NOT NULL, last_seen_wall REAL NOT NULL,
    state TEXT NOT NULL CHECK (state IN ('active', 'cleared', 'superseded')),
    acknowledged_wall REAL, acknowledged_by TEXT);
CREATE TABLE IF NOT EXISTS events (
    id INTEGER PRIMARY KEY, condition_id INTEGER REFERENCES conditions(id), vehicle_id INTEGER NOT NULL,
    time_s REAL NOT NULL, onset_s REAL, severity INTEGER NOT NULL, kind INTEGER NOT NULL,
    state INTEGER NOT NULL, source TEXT NOT NULL, component INTEGER NOT NULL, pattern INTEGER NOT NULL,
    text TEXT NOT NULL, statistic REAL, threshold REAL, confidence REAL, wall REAL NOT NULL);
CREATE INDEX IF NOT EXISTS open_conditions ON conditions (vehicle_id, source, component, state);
"""
RAISED, CLEARED = 1, 2          # FTC_ALERT_STATE (ftc_bus/dialect/ftc.xml)
COLUMNS = ("id", "vehicle_id", "source", "component", "kind", "pattern", "severity", "text", "onset_s",
           "first_seen_s", "last_seen_s", "first_seen_wall", "last_seen_wall", "state", "acknowledged_wall",
           "acknowledged_by")


def _finite(value) -> float | None:
    """A number as stored: NaN and ±inf become NULL (SQLite would refuse or mangle them)."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        return None
    return v if math.isfinite(v) else None


class AlertHistory:
    def __init__(self, path: str | Path = ":memory:"):
        self.path = str(path)
        if self.path != ":memory:":
            Path(self.path).parent.mkdir(parents=True, exist_ok=True)
        self.db = sqlite3.connect(self.path, timeout=5.0, isolation_level=None)   # autocommit per statement
        self.db.row_factory = sqlite3.Row
        if self.path != ":memory:":
            self.db.execute("PRAGMA journal_mode=WAL")
        self.db.executescript(SCHEMA)

    def close(self) -> None:
        self.db.close()

    def record(self, vehicle_id: int, alert, wall: float | None = None) -> int | None:
        """One alert as received (a ftc_bus.messages.Alert); returns the condition it belongs to
        (None for a CLEARED with nothing open)."""
        wall = time.time() if wall is None else wall
        t_s, onset_s = alert.time_usec / 1e6, alert.onset_usec / 1e6
        key = (vehicle_id, alert.source, alert.component)
        with self.db:                                    # one transaction: the event and its condition
            self.db.execute("BEGIN")
            open_row = self.db.execute("SELECT id, kind, pattern FROM conditions WHERE vehicle_id = ? AND source = ? "
                                       "AND component = ? AND state = 'active'", key).fetchone()
            condition = None
            if alert.state == CLEARED:
                if open_row is not None:
                    condition = open_row["id"]
                    self.db.execute("UPDATE conditions SET state = 'cleared', last_seen_s = ?, last_seen_wall = ? "
                                    "WHERE id = ?", (t_s, wall, condition))
            elif open_row is not None and (open_row["kind"], open_row["pattern"]) == (alert.kind, alert.pattern):
                condition = open_row["id"]
                self.db.execute("UPDATE conditions SET last_seen_s = ?, last_seen_wall = ?, text = ?, severity = ? "
                                "WHERE id = ?", (t_s, wall, alert.text, alert.severity, condition))
            else:
                if open_row is not None:
                    self.db.execute("UPDATE conditions SET state = 'superseded' WHERE id = ?", (open_row["id"],))
                condition = self.db.execute(
                    "INSERT INTO conditions (vehicle_id, source, component, kind, pattern, severity, text, onset_s, "
                    "first_seen_s, last_seen_s, first_seen_wall, last_seen_wall, state) "
                    "VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, 'active')",
                    key + (alert.kind, alert.pattern, alert.severity, alert.text, _finite(onset_s), t_s, t_s,
                           wall, wall)).lastrowid
            self.db.execute(
                "INSERT INTO events (condition_id, vehicle_id, time_s, onset_s, severity, kind, state, source, "
                "component, pattern, text, statistic, threshold, confidence, wall) "
                "VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
                (condition, vehicle_id, t_s, _finite(onset_s), alert.severity, alert.kind, alert.state, alert.source,
                 alert.component, alert.pattern, alert.text, _finite(alert.statistic), _finite(alert.threshold),
                 _finite(alert.confidence), wall))
        return condition

    def acknowledge(self, condition_id: int, by: str, wall: float | None = None) -> bool:
        """False when there is no such condition or it is already acknowledged (the first
        acknowledgement is kept)."""
        wall = time.time() if wall is None else wall
        cur = self.db.execute("UPDATE conditions SET acknowledged_wall = ?, acknowledged_by = ? "
                              "WHERE id = ? AND acknowledged_wall IS NULL", (wall, by, condition_id))
        return cur.rowcount == 1

    def conditions(self, vehicle_id: int | None = None, active_only: bool = False) -> list[dict]:
        where, args = [], []
        if vehicle_id is not None:
            where.append("vehicle_id = ?")
            args.append(vehicle_id)
        if active_only:
            where.append("state = 'active'")
        sql = "SELECT * FROM conditions" + (" WHERE " + " AND ".join(where) if where else "") + " ORDER BY id"
        return [dict(r) for r in self.db.execute(sql, args)]

    def events(self, condition_id: int | None = None) -> list[dict]:
        if condition_id is None:
            return [dict(r) for r in self.db.execute("SELECT * FROM events ORDER BY id")]
        return [dict(r) for r in self.db.execute("SELECT * FROM events WHERE condition_id = ? ORDER BY id",
                                                 (condition_id,))]

    def export(self, path: str | Path) -> int:
        """Write the conditions with their events: .json (nested) or .csv (one row per condition);
        returns the number of conditions written."""
        path = Path(path)
        rows = self.conditions()
        if path.suffix == ".json":
            for row in rows:
                row["events"] = self.events(row["id"])
            path.write_text(json.dumps(rows, indent=1))
        elif path.suffix == ".csv":
            with path.open("w", newline="") as f:
                writer = csv.DictWriter(f, fieldnames=COLUMNS)
                writer.writeheader()
                writer.writerows(rows)
        else:
            raise ValueError(f"export format from the file name: .csv or .json, got {path.name!r}")
        return len(rows)
