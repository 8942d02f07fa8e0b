"""What a study runs on: the arm and the path, the paper's or a config's own.

A sweep config (and through it a worst-case search and the variants a tuning run draws)
may name an arm and a path::

    [arm]                                  # default: the paper's arm
    urdf = "panda.urdf"                    # relative to the config file
    tip = "panda_link8"
    floating_base = false                  # true: the URDF's root link is the vehicle's
                                           # body (its mass, CG, inertia); needs [vehicle]
    cylinders = { panda_link4 = [{ start = [0, 0, -0.1], end = [0, 0, 0.1], diameter = 0.1 }] }

    [path]                                 # default: the paper's ABCDEFGHI
    segments = [
      { line = { start = [0.47, 0.0, 0.52], end = [0.57, 0.0, 0.52] } },
      { arc = { centre = [0.57, 0.05, 0.52], start = [0.57, 0.0, 0.52], normal = [0, 0, 1],
                sweep = 1.5707963 } },
    ]
    rotation = [[1, 0, 0], [0, -1, 0], [0, 0, -1]]  # held along the path ("free": position)
    initial_position = [0.47, 0.0, 0.52]   # default: the path's start
    initial_guess_deg = [0, -17, 0, -126, 0, 115, 46]

Everything is read and checked here (the URDF loaded, the path built, the IK solved along
the whole path and at the initial position), before any closed loop compiles or any output
folder is made; every error names the key.
"""

from __future__ import annotations

import dataclasses
import hashlib
import os
from typing import Any, NamedTuple

import jax
import numpy as np

from ..base._errors import InputError
from ..physics._arm import Arm, paper_arm
from ..physics._arm_checks import improper_rotations
from ..physics._urdf import Cylinder, load_urdf
from ..sim._config import SimConfig
from ..sim._path import PAPER_ORIENTATION, Reference, make_reference
from ..sim._reach import check_reach
from ..sim._segments import make_path
from ._validate import unknown
from ._vehicle_scene import VehicleScene

ARM_KEYS = ("urdf", "tip", "base", "cylinders", "hydrodynamics", "floating_base")
PATH_KEYS = ("segments", "rotation", "initial_position", "initial_guess_deg")
FREE_ROTATION = "free"  # [path].rotation: the orientation left free, the position tracked
_CYLINDER_KEYS = ("start", "end", "diameter")
_CYLINDER_COEFFICIENTS = ("drag_coefficient", "added_mass_coefficient")
_CYLINDER_OPTIONS = (*_CYLINDER_COEFFICIENTS, "flooded")


class Scene(NamedTuple):
    """The arm and path of a study (each None: the paper's).

    Attributes:
        urdf: absolute path of the arm's URDF, or None.
        arm_options: `load_urdf` keywords (tip, base, cylinders, hydrodynamics; and
            floating_base: the URDF's root link the vehicle's dry body).
        segments: `make_path` segments, or None.
        path_options: `make_reference` keywords (rotation, initial_position,
            initial_guess_deg).
        urdf_sha256: the URDF text's digest (what a resumed sweep must find again).
        vehicle: the `VehicleScene` the arm rides on (`[vehicle]`), or None: a fixed base.
    """

    urdf: str | None = None
    arm_options: dict | None = None
    segments: tuple | None = None
    path_options: dict | None = None
    urdf_sha256: str | None = None
    vehicle: VehicleScene | None = None

    @property
    def is_paper(self) -> bool:
        return self.urdf is None and self.segments is None

    def arm(self, dtype=None) -> Arm:
        """The plant's nominal arm."""
        if self.urdf is None:
            return paper_arm(dtype=dtype)
        loaded = _load(self.urdf, self.arm_options, dtype)
        return loaded[0] if self.floating_base else loaded

    @property
    def floating_base(self) -> bool:
        """Whether the URDF's root link is the vehicle's body (`[arm] floating_base`)."""
        return bool((self.arm_options or {}).get("floating_base", False))

    def floating_body(self, dtype=None):
        """The URDF's root link as a `FloatingBase` (`[arm] floating_base`), or None."""
        return _load(self.urdf, self.arm_options, dtype)[1] if self.floating_base else None

    def vehicle_for(self, arm: Arm, joints=None, trim: bool | None = None):
        """The study's nominal `Vehicle` for `arm` (`VehicleScene.vehicle`), its dry body
        the URDF's root link's when the arm has a floating base."""
        return self.vehicle.vehicle(arm, joints, trim, body=self.floating_body(arm.dtype))

    def reference(self, arm: Arm, sim: SimConfig) -> Reference:
        """The desired motion along the scene's path for `sim`."""
        if self.segments is None:
            return make_reference(arm, sim)
        path = make_path(self.segments, dtype=arm.dtype)
        return make_reference(arm, sim, path, **self.path_options)

    def start_joints(self, arm: Arm, sim: SimConfig) -> jax.Array:
        """The joints where the path starts (the IK of its first sample), from a reference
        over one record interval: the first sample of any horizon's."""
        first = dataclasses.replace(sim, horizon=sim.record_interval)
        return self.reference(arm, first).q[0]

    def record(self) -> dict | None:
        """What decides the results, as plain JSON data (None for the paper's)."""
        if self.is_paper:
            return None if self.vehicle is None else dict(vehicle=self.vehicle.record())
        cylinders = (self.arm_options or {}).get("cylinders")
        on = {} if self.vehicle is None else dict(vehicle=self.vehicle.record())
        return dict(
            **on,
            urdf=self.urdf and os.path.basename(self.urdf),
            urdf_sha256=self.urdf_sha256,
            arm={k: v for k, v in (self.arm_options or {}).items() if k != "cylinders"},
            cylinders=None
            if cylinders is None
            else {k: [c._asdict() for c in v] for k, v in cylinders.items()},
            segments=self.segments and [list(map(_plain, s)) for s in self.segments],
            path={k: _plain(v) for k, v in (self.path_options or {}).items()},
        )


def _plain(x):
    return np.asarray(x).tolist() if not isinstance(x, str) else x


def _load(urdf: str, options: dict | None, dtype) -> Arm:
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the parse already said which links are dry
        return load_urdf(urdf, dtype=dtype, **(options or {}))


def _vector(where: str, x, size: int) -> tuple[float, ...]:
    values = np.asarray(x, dtype=float) if _numbers(x) else None
    if values is None or values.shape != (size,) or not np.all(np.isfinite(values)):
        raise ValueError(f"{where} must be {size} finite numbers, got {x!r}")
    return tuple(float(v) for v in values)


def _numbers(x) -> bool:
    flat = x if isinstance(x, list) else [x]
    flat = [v for row in flat for v in (row if isinstance(row, list) else [row])]
    return all(isinstance(v, int | float) and not isinstance(v, bool) for v in flat)


def _keyed(where: str, spec, keys, optional=()) -> None:
    """`spec` is a table of exactly `keys` (and any of `optional`), or ValueError
    naming `where`."""
    if not isinstance(spec, dict):
        raise ValueError(f"{where} must be a table with {', '.join(keys)}, got {spec!r}")
    unknown(f"{where}.", spec, (*keys, *optional))
    missing = [k for k in keys if k not in spec]
    if missing:
        raise ValueError(f"{where} lacks {missing[0]!r}")


def _cylinders(where: str, table) -> dict[str, tuple[Cylinder, ...]]:
    if not isinstance(table, dict):
        raise ValueError(f"{where} must be a table of link names, got {table!r}")
    out = {}
    for link, bodies in table.items():
        if not isinstance(bodies, list):
            raise ValueError(f"{where}.{link} must be a list of cylinders, got {bodies!r}")
        rows = []
        for i, body in enumerate(bodies):
            at = f"{where}.{link}[{i}]"
            _keyed(at, body, _CYLINDER_KEYS, _CYLINDER_OPTIONS)
            diameter = _vector(f"{at}.diameter", [body["diameter"]], 1)[0]
            if diameter <= 0:
                raise ValueError(f"{at}.diameter must be positive, got {diameter}")
            coefficients = {}
            for name in _CYLINDER_COEFFICIENTS:
                if name in body:
                    value = _vector(f"{at}.{name}", [body[name]], 1)[0]
                    if value < 0:
                        raise ValueError(f"{at}.{name} must be non-negative, got {value}")
                    coefficients[name] = value
            flooded = body.get("flooded", False)
            if not isinstance(flooded, bool):
                raise ValueError(f"{at}.flooded must be true or false, got {flooded!r}")
            rows.append(Cylinder(_vector(f"{at}.start", body["start"], 3),
                                 _vector(f"{at}.end", body["end"], 3), diameter,
                                 flooded=flooded, **coefficients))  # fmt: skip
        out[link] = tuple(rows)
    return out


def _segment(where: str, item) -> tuple:
    if not isinstance(item, dict) or len(item) != 1 or next(iter(item)) not in ("line", "arc"):
        raise ValueError(
            f"{where} must be {{ line = {{...}} }} or {{ arc = {{...}} }}, got {item!r}"
        )
    kind, spec = next(iter(item.items()))
    keys = ("start", "end") if kind == "line" else ("centre", "start", "normal", "sweep")
    _keyed(f"{where}.{kind}", spec, keys)
    values = [
        _vector(
            f"{where}.{kind}.{k}", spec[k] if k != "sweep" else [spec[k]], 3 if k != "sweep" else 1
        )
        for k in keys
    ]
    if kind == "arc":
        values[-1] = values[-1][0]
    return (kind, *values)


def parse_scene(data: dict[str, Any], source: str) -> Scene:
    """The `[arm]` and `[path]` tables of a config (either may be absent).

    Args:
        data: the parsed TOML.
        source: the config file, to resolve `arm.urdf` against its folder.

    Raises:
        ValueError: naming the first bad key; a URDF `load_urdf` refuses; a path
            whose segments do not join; a path or initial position out of the arm's
            reach; an IK start that is not one angle per joint.
    """
    arm_table, path_table = data.get("arm"), data.get("path")
    if arm_table is None and path_table is None:
        return Scene()
    urdf = options = digest = None
    if arm_table is not None:
        unknown("arm.", arm_table, ARM_KEYS)
        if not isinstance(arm_table.get("urdf"), str) or not arm_table["urdf"]:
            raise ValueError("arm.urdf must name a URDF file (relative to the config)")
        urdf = os.path.join(os.path.dirname(os.path.abspath(source)), arm_table["urdf"])
        options = {}
        for key in ("tip", "base"):
            if key in arm_table:
                if not isinstance(arm_table[key], str) or not arm_table[key]:
                    raise ValueError(f"arm.{key} must be a link name, got {arm_table[key]!r}")
                options[key] = arm_table[key]
        if "floating_base" in arm_table:
            if not isinstance(arm_table["floating_base"], bool):
                raise ValueError("arm.floating_base must be true or false")
            options["floating_base"] = arm_table["floating_base"]
        if "hydrodynamics" in arm_table:
            if not isinstance(arm_table["hydrodynamics"], bool):
                raise ValueError("arm.hydrodynamics must be true or false")
            options["hydrodynamics"] = arm_table["hydrodynamics"]
        if "cylinders" in arm_table:
            options["cylinders"] = _cylinders("arm.cylinders", arm_table["cylinders"])
        try:
            arm = _load(urdf, options, None)  # every refusal now, naming the URDF's problem
            arm = arm[0] if options.get("floating_base") else arm
        except ValueError as err:
            raise ValueError(f"arm.urdf: {err}") from None
        with open(urdf, "rb") as f:
            digest = hashlib.sha256(f.read()).hexdigest()
        if path_table is None:
            raise ValueError("an [arm] of your own needs a [path] in its workspace")
    segments = path_options = None
    if path_table is not None:
        unknown("path.", path_table, PATH_KEYS)
        items = path_table.get("segments")
        if not isinstance(items, list) or not items:
            raise ValueError("path.segments must be a non-empty list of lines and arcs")
        segments = tuple(_segment(f"path.segments[{i}]", s) for i, s in enumerate(items))
        try:
            make_path(segments)
        except ValueError as err:
            raise ValueError(f"path.segments: {err}") from None
        rotation = path_table.get("rotation", [list(r) for r in PAPER_ORIENTATION])
        if rotation == FREE_ROTATION:  # the position alone is tracked
            rows = None
        else:
            rows = (
                [_vector(f"path.rotation[{i}]", r, 3) for i, r in enumerate(rotation)]
                if isinstance(rotation, list) and len(rotation) == 3
                else None
            )
            if rows is None:
                raise ValueError(
                    f"path.rotation must be 3 rows of 3 numbers or {FREE_ROTATION!r}, "
                    f"got {rotation!r}"
                )
            if improper_rotations(np.asarray(rows)[None]):
                raise ValueError("path.rotation is not a proper rotation matrix")
        first = segments[0]
        start = path_table.get(
            "initial_position", list(first[1] if first[0] == "line" else first[2])
        )
        path_options = dict(
            rotation=rows, initial_position=_vector("path.initial_position", start, 3)
        )
        arm = paper_arm() if urdf is None else arm
        joints = arm.num_joints
        if rows is not None and joints < 6:
            raise ValueError(
                f"path.rotation: an arm of {joints} joints cannot hold a full pose along a "
                f'path: give rotation = "{FREE_ROTATION}" to track the position alone'
            )
        if "initial_guess_deg" in path_table:
            guess = path_table["initial_guess_deg"]
            if not isinstance(guess, list) or len(guess) != joints:
                raise ValueError(
                    f"path.initial_guess_deg must be {joints} angles, one per joint of the "
                    f"arm, got {guess!r}"
                )
            path_options["initial_guess_deg"] = _vector("path.initial_guess_deg", guess, joints)
        _check_reach(arm, segments, path_options)
    return Scene(urdf, options, segments, path_options, digest)


_REACH_KEYS = {"path": "path.segments", "initial_position": "path.initial_position"}


def _check_reach(arm: Arm, segments, path_options: dict) -> None:
    """The IK along the whole path and at the initial position, now: an arm that cannot
    reach them is refused while the config is read, not after a run has claimed its
    output folder (`check_reach`)."""
    try:
        check_reach(arm, make_path(segments, dtype=arm.dtype), **path_options)
    except InputError as err:
        if err.parameter not in _REACH_KEYS:
            raise
        raise ValueError(err.named(_REACH_KEYS[err.parameter])) from None
