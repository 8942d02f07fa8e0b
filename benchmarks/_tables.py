"""Benchmark results as data: tables of rows, their markdown, their JSON. Pure Python (no JAX),
so that `run.py --render-only` and `--compare` run without importing the package.

A benchmark's result is a dict:

    {"benchmark": "closed_loop", "settings": {...}, "machine": "...",
     "tables": [table, ...], "notes": ["...", ...]}

and a table is

    {"id": "closed_loop", "title": "...", "description": "one sentence",
     "columns": [{"key": "batch", "label": "batch", "format": "d"}, ...],
     "key": ["plant", "batch"],          # the columns that name a row (for --compare)
     "rows": [{"plant": "recursive", "batch": 1, ...}, ...]}

Values in rows are raw numbers (seconds, not milliseconds rounded for print); a column's
`format` is a Python format spec used only when rendering.
"""

from __future__ import annotations

import argparse
import json
import math
import sys


def table(id, title, description, columns, rows, key=()):
    """A table; `columns` as (key, label, format) triples."""
    return dict(
        id=id,
        title=title,
        description=description,
        columns=[dict(key=k, label=label, format=fmt) for k, label, fmt in columns],
        key=list(key),
        rows=list(rows),
    )


def cell(value, fmt: str = "") -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "–"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if fmt and isinstance(value, (int, float)):
        return format(value, fmt)
    return str(value)


def markdown(t: dict) -> str:
    """The table as GitHub markdown (header, rule, one line per row)."""
    columns = t["columns"]
    lines = ["| " + " | ".join(c["label"] for c in columns) + " |"]
    lines.append("|" + "---|" * len(columns))
    for row in t["rows"]:
        cells = [cell(row.get(c["key"]), c["format"]) for c in columns]
        lines.append("| " + " | ".join(c.replace("|", "\\|") for c in cells) + " |")
    return "\n".join(lines)


def print_result(result: dict, file=None) -> None:
    """What a benchmark script prints when run alone: machine, settings, tables, notes."""
    file = file or sys.stdout
    if result.get("machine"):
        print(f"machine: {result['machine']}", file=file)
    if result.get("summary"):
        print(result["summary"], file=file)
    for t in result["tables"]:
        print(f"\n{t['title']}: {t['description']}\n", file=file)
        print(markdown(t), file=file)
    for note in result.get("notes", ()):
        print(f"\n{note}", file=file)
    file.flush()


def progress(message: str) -> None:
    """A line on stderr while a long benchmark runs (the tables come at the end)."""
    print(f"  ... {message}", file=sys.stderr, flush=True)


def add_json_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--json", metavar="PATH", help="also write the result as JSON to PATH")


def finish(result: dict, args) -> None:
    """Print the result; write it as JSON where --json asks."""
    print_result(result)
    if getattr(args, "json", None):
        with open(args.json, "w") as f:
            json.dump(result, f, indent=1, default=_json_default)
            f.write("\n")


def _json_default(value):
    # NumPy scalars and 0-d arrays.
    if hasattr(value, "item"):
        return value.item()
    if hasattr(value, "tolist"):
        return value.tolist()
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")


def find_table(result: dict, id: str) -> dict | None:
    return next((t for t in result.get("tables", ()) if t["id"] == id), None)


def find_rows(t: dict | None, **match) -> list[dict]:
    if t is None:
        return []
    return [r for r in t["rows"] if all(r.get(k) == v for k, v in match.items())]
