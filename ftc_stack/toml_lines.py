"""Where a key is in a TOML text: the line of every table header and key, by its path (for errors
that name the line that set a field)."""

from __future__ import annotations

import re


def key_lines(text: str) -> dict[tuple, int]:
    """Line number of every table header and key in a TOML text, by path: ("scenarios", 3, "faults",
    0, "at_s"). Enough of TOML for locating errors: headers, arrays of tables, dotted keys."""
    lines: dict[tuple, int] = {}
    counts: dict[tuple, int] = {}
    table: tuple = ()

    def resolve(parts: list[str], array: bool) -> tuple:
        path: list = []
        for i, part in enumerate(parts):
            path.append(part)
            key = tuple(path)
            if array and i == len(parts) - 1:
                counts[key] = counts.get(key, 0) + 1
                path.append(counts[key] - 1)
            elif key in counts:
                path.append(counts[key] - 1)
        return tuple(path)

    def split(dotted: str) -> list[str]:
        return [p.strip().strip('"\'') for p in dotted.split(".")]

    for number, raw in enumerate(text.splitlines(), start=1):
        line = raw.strip()
        if m := re.match(r"^\[\[([^\[\]]+)\]\]", line):
            table = resolve(split(m.group(1)), array=True)
            lines[table] = number
        elif m := re.match(r"^\[([^\[\]]+)\]", line):
            table = resolve(split(m.group(1)), array=False)
            lines[table] = number
        elif m := re.match(r"^([A-Za-z0-9_\-\"'. ]+?)\s*=", line):
            lines.setdefault(table + tuple(split(m.group(1))), number)
    return lines


def line_of(lines: dict[tuple, int], field: tuple) -> int | None:
    """The line of a field, else of the start of the array it names, else of its nearest table."""
    for prefix in [field, field + (0,)] + [field[:n] for n in range(len(field) - 1, 0, -1)]:
        if prefix in lines:
            return lines[prefix]
    return None
