"""Results on disk: atomic writes, the sweep folder (manifest and chunk files), CSV.

Every file is written whole to a temporary name and renamed onto its path, so a
killed run leaves either the old file or the new one, never half of one.
"""

from __future__ import annotations

import csv
import glob
import io
import json
import os
import sys
import zipfile
from collections.abc import Callable, Iterable

import numpy as np

from ._metrics import Metrics

MANIFEST_FORMAT = 1


def atomic_write(path: str, write: Callable) -> str:
    """Writes via `write(binary file)` to a temporary file, then renames it onto `path`."""
    folder, name = os.path.split(path)
    tmp = os.path.join(folder, f".tmp-{os.getpid()}-{name}")
    with open(tmp, "wb") as f:
        write(f)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)
    return path


def write_text(path: str, text: str) -> str:
    """`text` to `path`, atomically."""
    data = text.encode()
    return atomic_write(path, lambda f: f.write(data))


def _cell(x) -> str:
    if isinstance(x, str):
        return x
    if isinstance(x, bool | np.bool_ | int | np.integer):
        return str(int(x))
    return repr(float(x))  # shortest text that reads back exactly


def write_csv(path: str, columns, rows: Iterable) -> str:
    """A CSV with header `columns` and one line per row (sequences of cells), atomically.

    Numbers are written exactly (floats as their shortest round-trip repr).
    """
    text = io.StringIO()
    writer = csv.writer(text, lineterminator="\n")
    writer.writerow(columns)
    for row in rows:
        writer.writerow([_cell(x) for x in row])
    return write_text(path, text.getvalue())


def write_table_csv(path: str, table: dict[str, np.ndarray]) -> str:
    """Columns of equal length as a CSV, atomically."""
    columns = list(table)
    return write_csv(path, columns, zip(*(table[c] for c in columns), strict=True))


def read_variants_csv(path: str) -> dict[str, np.ndarray]:
    """variants.csv back as columns (variant, controller: int; diverged: bool; rest: float)."""
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    header, body = rows[0], rows[1:]
    out = {}
    for j, name in enumerate(header):
        col = [r[j] for r in body]
        if name in ("variant", "controller"):
            out[name] = np.asarray(col, np.int64)
        elif name == "diverged":
            out[name] = np.asarray(col, np.int64).astype(bool)
        else:
            out[name] = np.asarray(col, np.float64)
    return out


# -- the sweep folder ---------------------------------------------------------------------


def differences(a, b, path="") -> list[str]:
    """Dotted keys where two JSON-like trees differ."""
    if isinstance(a, dict) and isinstance(b, dict):
        out = []
        for key in sorted(set(a) | set(b)):
            out += differences(a.get(key), b.get(key), f"{path}.{key}" if path else key)
        return out
    return [] if a == b else [path]


def open_folder(out_dir: str, manifest: dict) -> str:
    """Creates `out_dir`, or checks that it holds this sweep; returns its chunk folder.

    Raises:
        ValueError: if `out_dir` holds another sweep, or files but no manifest.
    """
    path = os.path.join(out_dir, "manifest.json")
    chunk_dir = os.path.join(out_dir, "chunks")
    # a JSON round trip, so tuples and lists compare equal
    manifest = json.loads(json.dumps(manifest))
    if os.path.exists(path):
        with open(path) as f:
            old = json.load(f)
        diff = differences(old, manifest)
        if diff:
            raise ValueError(
                f"{out_dir} holds a sweep made with a different config or seed (differs in: "
                f"{', '.join(diff)}); give another --out, or delete the folder to start over"
            )
    else:
        if os.path.isdir(out_dir) and os.listdir(out_dir):
            raise ValueError(f"{out_dir} is not empty and holds no sweep manifest.json")
        os.makedirs(out_dir, exist_ok=True)
        write_text(path, json.dumps(manifest, indent=2))
    os.makedirs(chunk_dir, exist_ok=True)
    for stale in glob.glob(os.path.join(chunk_dir, ".tmp-*")):  # from a killed run
        os.remove(stale)
    for path in chunk_files(chunk_dir):  # writes are atomic, but disks fill up
        try:
            with np.load(path) as data:
                [data[key] for key in ("rows", *Metrics._fields)]
        except (OSError, ValueError, KeyError, zipfile.BadZipFile) as err:
            print(
                f"sweep: dropping unreadable {path} ({err}); its runs are redone", file=sys.stderr
            )
            os.remove(path)
    return chunk_dir


def chunk_files(chunk_dir: str) -> list[str]:
    return sorted(glob.glob(os.path.join(chunk_dir, "runs-*.npz")))


def covered(chunk_dir: str, runs: int) -> np.ndarray:
    """(runs,) bool: which runs a chunk file holds."""
    seen = np.zeros(runs, bool)
    for path in chunk_files(chunk_dir):
        with np.load(path) as data:
            seen[data["rows"]] = True
    return seen


def plan(done: np.ndarray, chunk: int) -> list[np.ndarray]:
    """The missing runs, by chunk of the fixed grid [k chunk, (k+1) chunk)."""
    out = []
    for start in range(0, len(done), chunk):
        rows = np.arange(start, min(start + chunk, len(done)))
        rows = rows[~done[rows]]
        if len(rows):
            out.append(rows)
    return out


def write_chunk(chunk_dir: str, rows: np.ndarray, metrics: Metrics) -> str:
    path = os.path.join(chunk_dir, f"runs-{rows[0]:08d}-{rows[-1]:08d}.npz")
    arrays = {field: np.asarray(getattr(metrics, field)) for field in Metrics._fields}
    return atomic_write(path, lambda f: np.savez(f, rows=rows, **arrays))


def load_chunks(chunk_dir: str, runs: int) -> dict[str, np.ndarray]:
    """Metrics field -> (runs,) array, from the chunk files (each run exactly once)."""
    out = {f: np.zeros(runs, bool if f == "diverged" else np.float64) for f in Metrics._fields}
    owner = np.full(runs, -1)
    files = chunk_files(chunk_dir)
    for k, path in enumerate(files):
        with np.load(path) as data:
            rows = data["rows"]
            if (owner[rows] >= 0).any():
                other = files[owner[rows][owner[rows] >= 0][0]]
                raise ValueError(f"{path} and {other} hold the same runs")
            owner[rows] = k
            for field in Metrics._fields:
                out[field][rows] = data[field]
    if (owner < 0).any():
        raise ValueError(f"{int((owner < 0).sum())} runs are missing from {chunk_dir}")
    return out
