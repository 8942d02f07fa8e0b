"""Paths of line and arc segments: `Path`, `make_path` (each segment checked, and that
they join), the paper's ABCDEFGHI (`paper_path`), and the time law that moves along a
path (`time_law`)."""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np

from ..base._dtypes import float_dtype
from ..base._enums import TimeLaw, choices


@dataclasses.dataclass(frozen=True)
class Path:
    """A path of line and arc segments, traversed once from start to end.

    Segment i is p(u) = origin_i + f(u) radial_i + g(u) lateral_i, u in [0, 1]:
    a line has f = u, g = 0 (radial_i is the whole chord); an arc of signed angle
    sweep_i has f = cos(u sweep_i), g = sin(u sweep_i) about its centre origin_i.

    Attributes:
        origin: (S, 3) line start or arc centre, m.
        radial: (S, 3) line chord, or the arc's start radius vector, m.
        lateral: (S, 3) zero for lines; n x radial for arcs about the unit normal n.
        sweep: (S,) arc angle, rad (0 for lines).
        is_arc: static, (S,) which segments are arcs.
    """

    origin: jax.Array
    radial: jax.Array
    lateral: jax.Array
    sweep: jax.Array
    is_arc: tuple[bool, ...] = dataclasses.field(metadata=dict(static=True))

    def segment_lengths(self) -> jax.Array:
        chord = jnp.linalg.norm(self.radial, axis=-1)
        arc = jnp.asarray(self.is_arc)
        return jnp.where(arc, chord * jnp.abs(self.sweep), chord)

    def length(self) -> jax.Array:
        return jnp.sum(self.segment_lengths())

    def point(self, sigma: jax.Array) -> jax.Array:
        """(3,) the point at arc length sigma (clipped to the path)."""
        lengths = self.segment_lengths()
        ends = jnp.cumsum(lengths)
        index = jnp.clip(jnp.searchsorted(ends, sigma), 0, len(self.is_arc) - 1)
        u = jnp.clip((sigma - (ends[index] - lengths[index])) / lengths[index], 0.0, 1.0)
        arc = jnp.asarray(self.is_arc)[index]
        angle = u * self.sweep[index]
        f = jnp.where(arc, jnp.cos(angle), u)
        g = jnp.where(arc, jnp.sin(angle), 0.0)
        return self.origin[index] + f * self.radial[index] + g * self.lateral[index]


jax.tree_util.register_dataclass(Path)  # static: the fields marked so


def _three(what: str, x) -> np.ndarray:
    """`x` as 3 finite numbers, or ValueError naming `what`."""
    try:
        p = np.asarray(x, float)
    except (TypeError, ValueError):
        p = None
    if p is None or p.shape != (3,) or not np.all(np.isfinite(p)):
        raise ValueError(f"{what} must be 3 finite numbers, got {x!r}")
    return p


def _angle(k: int, x) -> float:
    """`x` as a finite float, or ValueError naming segment `k`'s sweep."""
    try:
        value = None if isinstance(x, str | bytes | bool) else float(np.asarray(x).item())
    except (TypeError, ValueError):
        value = None
    if value is None or not np.isfinite(value):
        raise ValueError(f"path segment {k}: arc sweep must be a finite number (rad), got {x!r}")
    return value


_SEGMENT_FORMS = "('line', start, end) or ('arc', centre, start, normal, sweep)"


def make_path(segments, dtype=None) -> Path:
    """Builds a `Path` from segment descriptions, checking continuity.

    Args:
        segments: sequence of ("line", start, end) or ("arc", centre, start,
            normal, sweep) tuples (points in m, sweep in rad).
        dtype: float dtype.

    Returns:
        The path.

    Raises:
        ValueError: one line naming the segment: no segment at all, an unknown kind, a
            point that is not 3 finite numbers, a zero or non-finite arc normal or
            sweep, a zero-length segment, or a gap between consecutive segments.
    """
    if isinstance(segments, str | bytes) or not hasattr(segments, "__iter__"):
        raise ValueError(f"make_path takes a list of segments {_SEGMENT_FORMS}, got {segments!r}")
    segments = list(segments)
    if not segments:
        raise ValueError(f"make_path needs at least one segment {_SEGMENT_FORMS}, got none")
    rows, arcs, ends = [], [], []
    for k, seg in enumerate(segments):
        kind = seg[0] if isinstance(seg, tuple | list) and seg else None
        size = {"line": 3, "arc": 5}.get(kind) if isinstance(kind, str) else None
        if size is None:
            what = f"unknown kind {kind!r}" if isinstance(kind, str) else f"got {seg!r}"
            raise ValueError(f"path segment {k}: {what} (segments are {_SEGMENT_FORMS})")
        if len(seg) != size:
            raise ValueError(
                f"path segment {k}: a {kind} has {size - 1} values after its kind, got "
                f"{len(seg) - 1} (segments are {_SEGMENT_FORMS})"
            )
        names = ("start", "end") if kind == "line" else ("centre", "start", "normal")
        points = [
            _three(f"path segment {k}: {kind} {name}", x)
            for name, x in zip(names, seg[1 : 1 + len(names)], strict=True)
        ]
        if kind == "line":
            start, end = points
            rows.append((start, end - start, np.zeros(3), 0.0))
            first = start
        else:
            centre, start, normal = points
            sweep = _angle(k, seg[4])
            if not np.linalg.norm(normal) > 0:
                raise ValueError(f"path segment {k}: arc normal must not be zero, got {seg[3]!r}")
            normal = normal / np.linalg.norm(normal)
            radial = start - centre
            if abs(radial @ normal) > 1e-9:
                raise ValueError(
                    f"path segment {k}: arc start is not in the plane normal to its axis"
                )
            lateral = np.cross(normal, radial)
            rows.append((centre, radial, lateral, sweep))
            first = start
            end = centre + np.cos(sweep) * radial + np.sin(sweep) * lateral
        if np.linalg.norm(rows[-1][1]) == 0 or (kind == "arc" and sweep == 0):
            raise ValueError(f"path segment {k} has zero length")
        if ends and np.linalg.norm(first - ends[-1]) > 1e-6:
            raise ValueError(
                f"path segment {k} starts {np.linalg.norm(first - ends[-1]):.3g} m "
                f"from the end of segment {k - 1}"
            )
        ends.append(end)
        arcs.append(kind == "arc")
    dtype = float_dtype(dtype)
    stack = lambda i: jnp.asarray(np.stack([r[i] for r in rows]), dtype)
    return Path(stack(0), stack(1), stack(2), jnp.asarray([r[3] for r in rows], dtype), tuple(arcs))


def paper_path(dtype=None) -> Path:
    """The path ABCDEFGHI of Eq. (33), in the plane Z = 1 m: 16 + 2π m."""
    z = (0.0, 0.0, 1.0)
    return make_path(
        [
            ("line", (10.72, 0, 1), (10.72, -4, 1)),  # AB
            ("arc", (9.72, -4, 1), (10.72, -4, 1), z, -np.pi),  # BCD, through (9.72, -5)
            ("line", (8.72, -4, 1), (8.72, 4, 1)),  # DEF
            ("arc", (7.72, 4, 1), (8.72, 4, 1), z, np.pi),  # FGH, through (7.72, 5)
            ("line", (6.72, 4, 1), (6.72, 0, 1)),  # HI
        ],
        dtype=dtype,
    )


def time_law(t, horizon, kind: str = "quintic"):
    """Fraction of the path done at time t, and its first two derivatives.

    "quintic" (default): 10τ³ - 15τ⁴ + 6τ⁵, C², at rest at both ends.
    "linear": constant speed (jumps in velocity at the ends).
    Outside [0, horizon] the path holds its end: every law is at rest there.
    """
    tau = jnp.clip(t / horizon, 0.0, 1.0)
    moving = (t >= 0) & (t < horizon)
    if kind == "quintic":
        p = tau**3 * (10 - 15 * tau + 6 * tau**2)
        dp = 30 * tau**2 * (1 - tau) ** 2 / horizon
        ddp = 60 * tau * (1 - tau) * (1 - 2 * tau) / horizon**2
        return p, dp, ddp
    if kind == "linear":
        return tau, jnp.where(moving, 1.0 / horizon, 0.0) + 0 * tau, jnp.zeros_like(tau)
    raise ValueError(f"time law must be one of {choices(TimeLaw)}, got {kind!r}")
