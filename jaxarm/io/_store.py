"""Results on disk: atomic writes, the sweep folder (manifest and chunk files), CSV.

Every file is written whole to a temporary name and renamed onto its path, so a
killed run leaves either the old file or the new one, never half of one.
"""

from __future__ import annotations

import contextlib
import csv
import fcntl
import glob
import hashlib
import io
import json
import logging
import os
import zipfile
from collections.abc import Callable, Iterable, Iterator

import numpy as np

from ..base._errors import InputError
from ..sim._metrics import FLAGS, Metrics

log = logging.getLogger(__name__)

MANIFEST_FORMAT = 2  # 2: chunk size and jaxarm version in the manifest, sweep id in chunks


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


def write_npz(path: str, **arrays) -> str:
    """Named arrays to an uncompressed .npz at `path`, atomically."""
    return atomic_write(
        path, lambda f: np.savez(f, **{k: np.asarray(v) for k, v in arrays.items()})
    )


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
        elif name in FLAGS:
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


def sweep_id(manifest: dict) -> str:
    """A short hash of everything that decides a sweep's results (its manifest)."""
    text = json.dumps(manifest, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:16]


@contextlib.contextmanager
def folder_lock(out_dir: str) -> Iterator[None]:
    """Holds an exclusive lock on `out_dir` (out_dir/.lock) for the `with` block.

    The lock is `flock`ed on an open file, so the system releases it when the process
    ends, however it ends: a lock file left behind by a killed run is never stale.

    Raises:
        ValueError: if another process (or another call in this one) holds it.
    """
    path = os.path.join(out_dir, ".lock")
    handle = open(path, "a+")
    try:
        fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        handle.seek(0)
        holder = handle.read().strip() or "another process"
        handle.close()
        raise ValueError(
            f"{out_dir} is in use by {holder}; wait for it to finish or choose another folder"
        ) from None
    try:
        handle.seek(0)
        handle.truncate()
        handle.write(f"jaxarm pid {os.getpid()}\n")
        handle.flush()
        yield
    finally:
        handle.close()  # releases the lock


def _check_chunk(path: str, data, identity: str, runs: int) -> str | None:
    """Why the chunk file cannot be used (None: it can)."""
    if "sweep_id" not in data.files:
        return "it carries no sweep id (another sweep's, or an older jaxarm's)"
    if str(data["sweep_id"]) != identity:
        return f"it belongs to sweep {data['sweep_id']}, not {identity}"
    rows = data["rows"]
    if rows.ndim != 1 or not len(rows) or not np.issubdtype(rows.dtype, np.integer):
        return f"its rows have shape {rows.shape} and dtype {rows.dtype}"
    if rows.min() < 0 or rows.max() >= runs or len(np.unique(rows)) != len(rows):
        return f"its rows are out of range 0..{runs - 1} or repeated"
    for field in Metrics._fields:  # every study's (a vehicle's has more)
        if data[field].shape != rows.shape:
            return f"its {field} has shape {data[field].shape} for {len(rows)} rows"
    return None


def open_folder(out_dir: str, manifest: dict, runs: int) -> tuple[str, np.ndarray]:
    """Creates `out_dir`, or checks that it holds this sweep; returns its chunk folder
    and which of the runs (runs,) bool its chunk files already hold.

    Chunk files that are not this sweep's (another sweep id, none, bad rows or
    shapes, unreadable) are set aside as `*.npz.rejected` with a message, and their
    runs are computed again. A folder whose manifest.json is gone is adopted when
    every surviving chunk carries this sweep's id.

    Args:
        out_dir: the sweep folder.
        manifest: what decides this sweep's results.
        runs: how many runs the sweep has.

    Raises:
        ValueError: if `out_dir` holds another sweep, or files but no manifest and no
            chunk of this sweep, or cannot be written.
    """
    path = os.path.join(out_dir, "manifest.json")
    chunk_dir = os.path.join(out_dir, "chunks")
    manifest = json.loads(json.dumps(manifest))  # as check_sweep_folder compares it
    identity = sweep_id(manifest)
    adopted = check_sweep_folder(out_dir, manifest)
    if not os.path.exists(path):
        if adopted:
            log.warning(f"sweep: {out_dir} lost its manifest.json; adopting its {adopted} "
                        "chunk file(s) of this very sweep (same sweep id)")  # fmt: skip
        os.makedirs(out_dir, exist_ok=True)
        write_text(path, json.dumps(manifest, indent=2))
    os.makedirs(chunk_dir, exist_ok=True)
    for stale in glob.glob(os.path.join(chunk_dir, ".tmp-*")):  # from a killed run
        os.remove(stale)
    for chunk in chunk_files(chunk_dir):
        try:
            with np.load(chunk) as data:
                reason = _check_chunk(chunk, data, identity, runs)
        except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile) as err:
            reason = f"it is unreadable ({err})"  # writes are atomic, but disks fill up
        if reason is not None:
            log.warning(f"sweep: setting aside {chunk}: {reason}; its runs are computed again")
            os.replace(chunk, chunk + ".rejected")
    owner, _ = _owners(chunk_dir, runs)  # overlapping chunks: an error now, not after the runs
    return chunk_dir, owner >= 0


def check_sweep_folder(out_dir: str, manifest: dict) -> int:
    """`open_folder`'s refusals, writing nothing: a sweep checks its folder with it
    before it creates or locks the folder, so that a refused folder is left as it was.

    Returns:
        How many chunk files of this very sweep a folder that lost its manifest.json
        holds (0 where it has its manifest, or is empty or absent).

    Raises:
        ValueError: if `out_dir` holds another sweep, or files but no manifest and no
            chunk of this sweep.
    """
    path = os.path.join(out_dir, "manifest.json")
    manifest = json.loads(json.dumps(manifest))  # a JSON round trip: tuples equal lists
    if os.path.exists(path):
        try:
            with open(path) as f:
                old = json.load(f)
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
            raise ValueError(f"{path} is not a readable sweep manifest ({err})") from None
        diff = differences(old, manifest)
        if diff:
            raise ValueError(
                f"{out_dir} holds a sweep made with a different config or seed (differs in: "
                f"{', '.join(diff)}); choose another folder, or delete this one to start over"
            )
        return 0
    try:
        held = set(os.listdir(out_dir)) - {".lock"} if os.path.isdir(out_dir) else set()
    except OSError:
        return 0  # unreadable: `check_output_folder` names the problem
    if not held:
        return 0
    identity = sweep_id(manifest)
    mine = [p for p in chunk_files(os.path.join(out_dir, "chunks")) if _chunk_id(p) == identity]
    if not mine:
        raise ValueError(
            f"{out_dir} is not empty and holds no manifest.json, nor any chunk of this "
            "sweep; choose another folder, or delete this one to start over"
        )
    return len(mine)


def _chunk_id(path: str) -> str | None:
    try:
        with np.load(path) as data:
            return str(data["sweep_id"]) if "sweep_id" in data.files else None
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile):
        return None


def chunk_files(chunk_dir: str) -> list[str]:
    return sorted(glob.glob(os.path.join(chunk_dir, "runs-*.npz")))


def plan(done: np.ndarray, chunk: int) -> list[np.ndarray]:
    """The missing runs, by chunk of the fixed grid [k chunk, (k+1) chunk)."""
    out = []
    for start in range(0, len(done), chunk):
        rows = np.arange(start, min(start + chunk, len(done)))
        rows = rows[~done[rows]]
        if len(rows):
            out.append(rows)
    return out


def write_chunk(chunk_dir: str, rows: np.ndarray, metrics, identity: str) -> str:
    """The runs' metrics (`Metrics`, or any NamedTuple of (runs,) arrays: `UvmsMetrics`)
    as chunks/runs-FIRST-LAST.npz, tagged with the sweep id."""
    path = os.path.join(chunk_dir, f"runs-{rows[0]:08d}-{rows[-1]:08d}.npz")
    arrays = {field: np.asarray(getattr(metrics, field)) for field in metrics._fields}
    return write_npz(path, rows=rows, sweep_id=identity, **arrays)


def _owners(chunk_dir: str, runs: int) -> tuple[np.ndarray, list[str]]:
    """(runs,) index into the chunk files of the file holding each run (-1: none).

    Raises:
        ValueError: naming two files that hold the same run.
    """
    owner = np.full(runs, -1)
    files = chunk_files(chunk_dir)
    for k, path in enumerate(files):
        with np.load(path) as data:
            rows = data["rows"]
        taken = owner[rows] >= 0
        if taken.any():
            other = files[owner[rows][taken][0]]
            raise ValueError(f"{path} and {other} hold the same runs; delete one of them")
        owner[rows] = k
    return owner, files


def load_chunks(chunk_dir: str, runs: int, fields=Metrics._fields) -> dict[str, np.ndarray]:
    """Metrics field -> (runs,) array of each of `fields`, from the chunk files (each run
    exactly once)."""
    owner, files = _owners(chunk_dir, runs)
    if (owner < 0).any():
        raise ValueError(f"{int((owner < 0).sum())} runs are missing from {chunk_dir}")
    out = {f: np.zeros(runs, bool if f in FLAGS else np.float64) for f in fields}
    for path in files:
        with np.load(path) as data:
            for field in fields:
                out[field][data["rows"]] = data[field]
    return out


def check_output_folder(out_dir: str) -> str:
    """Creates `out_dir` if needed and proves it writable (a probe file, removed), so a
    run never finishes only to fail at writing its results.

    Raises:
        ValueError: if `out_dir` is a file, lies under one, or cannot be written.
    """
    if os.path.exists(out_dir) and not os.path.isdir(out_dir):
        raise InputError("out_dir", f"{out_dir} is a file, not a folder")
    try:
        os.makedirs(out_dir, exist_ok=True)
        probe = os.path.join(out_dir, f".probe-{os.getpid()}")
        with open(probe, "wb") as f:
            f.write(b"")
        os.remove(probe)
    except OSError as err:
        raise InputError(
            "out_dir", f"{out_dir}: cannot write there ({err.strerror or err})"
        ) from None
    return out_dir
