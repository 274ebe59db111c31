"""Performance records: the scripts write what they measured as JSON under docs/perf/, and
`python scripts/perf.py` turns every record there into docs/performance.md's tables.

    python scripts/corpus_run.py             # writes docs/perf/corpus.json
    python scripts/bench.py                  # writes docs/perf/bench.json
    python scripts/perf.py                   # rebuilds the measured part of docs/performance.md

A record holds the command that made it, the date, the machine (cores, Python, numpy, the
fixverify commit) and its rows; the page shows them as they were measured.
"""

from __future__ import annotations

import datetime
import json
import os
import platform
import subprocess
import sys

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")
FOLDER = os.path.join(ROOT, "docs", "perf")
PAGE = os.path.join(ROOT, "docs", "performance.md")
BEGIN = "<!-- measured: written by scripts/perf.py from docs/perf/*.json -->"
END = "<!-- end of measured -->"


def machine() -> dict:
    """Where a record was measured."""
    import numpy as np

    try:
        commit = subprocess.run(["git", "-C", ROOT, "rev-parse", "--short", "HEAD"],
                                capture_output=True, text=True, timeout=10).stdout.strip()
    except OSError:
        commit = ""
    return {"cores": os.cpu_count(), "python": platform.python_version(),
            "numpy": np.__version__, "platform": platform.platform(), "commit": commit or None}


def write_record(name: str, command: str, columns: list[str], rows: list[list],
                 notes: str = "") -> str:
    """Write docs/perf/NAME.json (atomically) and return its path."""
    sys.path.insert(0, ROOT)
    from fixverify.atomic import write_atomic

    os.makedirs(FOLDER, exist_ok=True)
    doc = {"name": name, "command": command,
           "date": datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
           "machine": machine(), "columns": columns, "rows": rows, "notes": notes}
    path = os.path.join(FOLDER, f"{name}.json")
    write_atomic(path, json.dumps(doc, indent=1) + "\n")
    return path


def _cell(v) -> str:
    if isinstance(v, float):
        return f"{v:.4g}"
    return "" if v is None else str(v)


def section(doc: dict) -> str:
    """One record as a markdown section: its command, date, machine and table."""
    m = doc["machine"]
    lines = [f"### `{doc['command']}`", "",
             f"{doc['date']}, {m['cores']} cores, Python {m['python']}, numpy {m['numpy']}, "
             f"fixverify {m.get('commit') or '?'}."]
    if doc.get("notes"):
        lines += ["", doc["notes"]]
    lines += ["", "| " + " | ".join(doc["columns"]) + " |",
              "|" + "---|" * len(doc["columns"])]
    lines += ["| " + " | ".join(_cell(v) for v in row) + " |" for row in doc["rows"]]
    return "\n".join(lines) + "\n"


def render() -> str:
    """docs/performance.md with its measured part rebuilt from every record."""
    text = open(PAGE, encoding="utf-8").read() if os.path.exists(PAGE) else "# Performance\n"
    records = sorted(p for p in os.listdir(FOLDER) if p.endswith(".json")) \
        if os.path.isdir(FOLDER) else []
    body = "\n".join(section(json.load(open(os.path.join(FOLDER, p), encoding="utf-8")))
                     for p in records)
    block = f"{BEGIN}\n\n## Measured\n\n{body}\n{END}\n"
    if BEGIN in text and END in text:
        head, rest = text.split(BEGIN, 1)
        return head + block + rest.split(END, 1)[1].lstrip("\n")
    return text.rstrip("\n") + "\n\n" + block


def main(argv=None) -> int:
    sys.path.insert(0, ROOT)
    from fixverify.atomic import write_atomic

    write_atomic(PAGE, render())
    print(f"wrote {os.path.relpath(PAGE, ROOT)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
