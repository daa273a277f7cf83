"""Write the generated parts of docs/ from the one source of truth of each: the message table of
docs/architecture.md from ftc_bus/messages.py's docstring (the wire), the scenario-file reference
of docs/user-guide.md from ftc_stack/scenario.py's docstring (the parser).

    .venv/bin/python tools/gen_docs.py           # rewrite them
    .venv/bin/python tools/gen_docs.py --check   # exit 1 when a generated part is stale
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def message_table() -> str:
    """The markdown table of ftc_bus/messages.py's docstring (its lines that start with '|')."""
    from ftc_bus import messages

    return "\n".join(line for line in (messages.__doc__ or "").splitlines() if line.startswith("|"))


def scenario_reference() -> str:
    """ftc_stack/scenario.py's docstring: every table of a scenario file and its fields."""
    from ftc_stack import scenario

    return "```\n" + (scenario.__doc__ or "").strip() + "\n```"


# file -> [(begin marker, end marker, the block's text)]
BLOCKS = {
    ROOT / "docs" / "architecture.md": [("<!-- messages table: generated from ftc_bus/messages.py -->",
                                         "<!-- end of messages table -->", message_table)],
    ROOT / "docs" / "user-guide.md": [("<!-- scenario files: generated from ftc_stack/scenario.py -->",
                                       "<!-- end of scenario files -->", scenario_reference)],
}


def render(text: str, blocks) -> str:
    for begin, end, block in blocks:
        start, stop = text.index(begin) + len(begin), text.index(end)
        text = text[:start] + "\n" + block() + "\n" + text[stop:]
    return text


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="exit 1 if docs/ is not what this would write")
    args = parser.parse_args(argv)
    sys.path.insert(0, str(ROOT))
    stale = []
    for path, blocks in BLOCKS.items():
        text = path.read_text()
        wanted = render(text, blocks)
        if wanted != text:
            stale.append(path)
            if not args.check:
                path.write_text(wanted)
    if args.check and stale:
        print(f"stale: {', '.join(str(p.relative_to(ROOT)) for p in stale)}; run .venv/bin/python tools/gen_docs.py")
        return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
