"""A search's checkpoint: the .npz written after every step (atomically), read back to
resume or to return a finished search, and refused, naming the settings that differ, where
it holds another search."""

from __future__ import annotations

import json
import os
import time
from typing import TYPE_CHECKING

import jax
import numpy as np

from ..io._store import differences, write_npz

if TYPE_CHECKING:
    from ._ascent import _Ascent


class _Checkpoint:
    """Where a search writes its progress after every step (atomically), if anywhere."""

    def __init__(self, path: str | None, key: str, seconds_before: float, settings: dict):
        self.path, self.key, self.settings = path, key, json.dumps(settings, sort_keys=True)
        self.seconds_before, self.tic = seconds_before, time.perf_counter()

    def seconds(self) -> float:
        """The search's time, over every session that worked on it."""
        return self.seconds_before + time.perf_counter() - self.tic

    def write(self, ascent: _Ascent, **more) -> None:
        if self.path is None:
            return
        leaves = {f"adam{i}": np.asarray(x) for i, x in enumerate(jax.tree.leaves(ascent.state))}
        more.setdefault("seconds", self.seconds())
        write_npz(
            self.path, key=self.key, settings=self.settings, raw=ascent.raw,
            history=np.asarray(ascent.history),
            values=ascent.best, best_metric=ascent.best_metric,
            grad_seconds=ascent.grad_seconds, **leaves, **more,
        )  # fmt: skip


def _read_checkpoint(path: str | None, key: str, settings: dict) -> dict:
    """The arrays of a checkpoint of this search ({} if none yet); one of another search
    is refused naming the settings that differ (where it records them)."""
    if path is None or not os.path.exists(path):
        return {}
    try:
        with np.load(path, allow_pickle=False) as f:
            saved = {k: f[k] for k in f.files}
    except (OSError, ValueError) as err:
        raise ValueError(f"{path} is not a readable search checkpoint ({err}); remove it") from None
    if str(saved.get("key")) != key:
        raise ValueError(
            f"{path} holds another search ({_what_differs(saved, settings)}): choose another "
            "folder or remove the file to start afresh"
        )
    return saved


def _what_differs(saved: dict, settings: dict) -> str:
    """'differs in: iterations, sim.horizon', or what can be said without its settings."""
    try:
        theirs = json.loads(str(saved["settings"]))
    except (KeyError, ValueError):
        theirs = None
    differ = [] if not isinstance(theirs, dict) else differences(theirs, settings)
    if not differ:
        return "other settings, box or draws"
    return f"differs in: {', '.join(differ)}"
