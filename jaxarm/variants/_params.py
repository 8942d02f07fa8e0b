"""The quantities a sweep can vary, as data: one table row per parameter.

Each parameter names where its value goes (`targets`: a path into `Case`, into
the plant `Arm` after "arm.", or into the plant's `Vehicle` after "vehicle.",
which a study without a vehicle skips) and how it gets there (`mode`): "set"
replaces the value, "scale" multiplies it, "add" shifts it. A path may end in
an index, "initial_offset[0]"; a "set" on a vector field (every cylinder's
diameter) fills it. One generic reader (`own_values`) and one writer
(`apply`) serve every row, so a new parameter is one line in `PARAMS`.
"""

from __future__ import annotations

import dataclasses
import re
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from ..base._domain import FRACTION, NON_NEGATIVE, POSITIVE, REAL, Domain
from ..base._enums import ParamMode, parse
from ..control._cases import GAIN_DOMAINS, Case, Gains
from ..physics._arm import Arm

_STEP = re.compile(r"^(\w+)(?:\[(\d+)\])?$")  # "field" or "field[i]"


class Param(NamedTuple):
    """A quantity a sweep can vary.

    Attributes:
        targets: paths the value goes to: "disturbance.onset", "gains.k_r",
            "initial_offset[2]", or "arm.fluid_density" for the plant.
        mode: "set", "scale" or "add".
        domain: values it can take.
        unit: for tables and plots.
        doc: what a value means.
    """

    targets: tuple[str, ...]
    mode: str
    domain: Domain
    unit: str
    doc: str

    @property
    def side(self) -> str:
        """ "plant" (the arm and water the controller does not know), "vehicle" (the
        vehicle's hull and thrusters, which its station keeper does not know) or "case"."""
        first = self.targets[0]
        if first.startswith("arm."):
            return "plant"
        return "vehicle" if first.startswith("vehicle.") else "case"


THRUSTERS = 8  # thruster1_efficiency ... thruster8_efficiency: the example layouts' count


def _param(target, mode, domain, unit, doc) -> Param:
    targets = (target,) if isinstance(target, str) else tuple(target)
    mode = parse(ParamMode, mode, "mode")
    return Param(targets, mode, domain, unit, doc)


PARAMS: dict[str, Param] = {
    "nominal_mass": _param("nominal.mass", "set", NON_NEGATIVE, "", "controller's M-hat = value x M"),
    "nominal_coriolis": _param("nominal.coriolis", "set", NON_NEGATIVE, "", "controller's C-hat = value x C"),
    "nominal_gravity": _param("nominal.gravity", "set", NON_NEGATIVE, "", "controller's G-hat = value x G"),
    "nominal_hydro": _param("nominal.hydro", "set", NON_NEGATIVE, "", "controller's tau_h-hat = value x tau_h"),
    "torque_scale": _param("disturbance.torque", "scale", NON_NEGATIVE, "", "tau_d = value x the case's tau_d"),
    "onset": _param("disturbance.onset", "set", NON_NEGATIVE, "s", "switch-on time of tau_d and F_ext"),
    "force_scale": _param(("disturbance.force", "disturbance.force_amplitude"), "scale", NON_NEGATIVE, "", "F_ext (constant and amplitude) x value"),
    "force_frequency": _param("disturbance.frequency", "set", NON_NEGATIVE, "rad/s", "frequency of F_ext"),
    "force_phase": _param("disturbance.phase", "add", REAL, "rad", "added to the phase of every F_ext component"),
    "initial_offset_x": _param("initial_offset[0]", "set", REAL, "m", "initial end-effector offset along x"),
    "initial_offset_y": _param("initial_offset[1]", "set", REAL, "m", "initial end-effector offset along y"),
    "initial_offset_z": _param("initial_offset[2]", "set", REAL, "m", "initial end-effector offset along z"),
    **{
        name: _param(f"gains.{name}", "set", GAIN_DOMAINS[name], "", f"Table 2 gain {name} (absolute value)")
        for name in Gains._fields
        if name != "force_gain"
    },
    "network_weight0": _param("weight0", "set", REAL, "", "every entry of the network's initial weights W-hat(0) (the paper's 0.2)"),
    "force_gain_scale": _param("gains.force_gain", "scale", POSITIVE, "", "K_F = scale x the case's K_F"),
    "fluid_density": _param(("arm.fluid_density", "vehicle.hull.fluid_density"), "set", POSITIVE, "kg/m^3", "the water's density (plant only; the arm's and its vehicle's)"),
    "drag_coefficient": _param("arm.drag_coefficient", "set", NON_NEGATIVE, "", "Morison C_D (plant only)"),
    "added_mass_coefficient": _param("arm.added_mass_coefficient", "set", NON_NEGATIVE, "", "Morison C_M (plant only)"),
    "link_diameter": _param("arm.cylinder_diameter", "set", POSITIVE, "m", "diameter of every cylinder (plant only)"),
    "link_density": _param("arm.link_density", "set", POSITIVE, "kg/m^3", "density of the solid links: mass and inertia (plant only)"),
    "current_speed": _param("arm.current_speed", "set", NON_NEGATIVE, "m/s", "speed of a horizontal current (plant only; the controller models still water)"),
    "current_heading": _param("arm.current_heading", "set", REAL, "rad", "the current's direction, from base x towards y (plant only)"),
    "current_variation": _param("arm.current_variation", "set", NON_NEGATIVE, "m/s", "standard deviation of the current's speed varying in time, a Gauss-Markov process with its own realization per variant (plant only)"),
    "current_time_constant": _param("arm.current_time_constant", "set", POSITIVE, "s", "correlation time of the current's variation (plant only)"),
    "vehicle_mass": _param(("vehicle.hull.mass", "vehicle.hull.inertia"), "scale", POSITIVE, "", "the hull's mass and inertia x value, its volume kept (a payload; vehicle only)"),
    "vehicle_added_mass": _param("vehicle.hull.added_mass", "scale", NON_NEGATIVE, "", "the hull's added mass M_A x value (vehicle only)"),
    "vehicle_damping": _param(("vehicle.hull.linear_damping", "vehicle.hull.quadratic_damping"), "scale", NON_NEGATIVE, "", "the hull's linear and quadratic damping x value (vehicle only)"),
    "vehicle_buoyancy": _param("vehicle.hull.volume", "scale", POSITIVE, "", "the hull's buoyancy x value (its displaced volume; vehicle only)"),
    **{
        f"vehicle_buoyancy_offset_{axis}": _param(f"vehicle.hull.center_of_buoyancy[{i}]", "add", REAL, "m", f"the hull's centre of buoyancy moved along body {axis} (vehicle only)")
        for i, axis in enumerate("xyz")
    },
    "thruster_efficiency": _param("vehicle.thrusters.efficiency", "set", FRACTION, "", "every thruster gives this fraction of its command (1 healthy, 0 failed; vehicle only)"),
    **{
        f"thruster{i + 1}_efficiency": _param(f"vehicle.thrusters.efficiency[{i}]", "set", FRACTION, "", f"thruster {i + 1} gives this fraction of its command (0: failed; vehicle only)")
        for i in range(THRUSTERS)
    },
}  # fmt: skip


def in_a_current(arm: Arm, names) -> Arm:
    """`arm`, given a current of speed zero (the same drag as still water, exactly) when
    any of the parameters `names` sets the current, and a variation of zero when any
    sets its variation, so that they have a field to set."""
    targets = {target for name in names for target in PARAMS[name].targets}
    if any(t.startswith("arm.current_") for t in targets) and arm.current_speed is None:
        arm = arm.replace(current_speed=0.0, current_heading=0.0)
    varies = {"arm.current_variation", "arm.current_time_constant"} & targets
    if varies and arm.current_variation is None:
        arm = arm.replace(current_variation=0.0)
    return arm


def _steps(path: str) -> list[tuple[str, int | None]]:
    steps = []
    for part in path.split("."):
        match = _STEP.match(part)
        if match is None:
            raise ValueError(f"bad parameter path {path!r}")
        steps.append((match[1], None if match[2] is None else int(match[2])))
    return steps


def _get(root, path: str) -> np.ndarray:
    node = root
    for field, index in _steps(path):
        node = getattr(node, field)
        if index is not None:
            node = np.asarray(node)[..., index]
    return np.asarray(node)


def _replace(node, field: str, value):
    if dataclasses.is_dataclass(node):
        return dataclasses.replace(node, **{field: value})
    return node._replace(**{field: value})


def _set(root, steps, update, xp):
    """`root` with the leaf at `steps` replaced by update(leaf); rebuilt, never mutated."""
    (field, index), rest = steps[0], steps[1:]
    child = getattr(root, field)
    if rest:
        return _replace(root, field, _set(child, rest, update, xp))
    if index is None:
        return _replace(root, field, update(xp.asarray(child)))
    if xp is np:
        child = np.array(child)
        child[:, index] = update(child[:, index])
        return _replace(root, field, child)
    child = jnp.asarray(child)
    return _replace(root, field, child.at[:, index].set(update(child[:, index])))


def _per_run(v: np.ndarray, x: np.ndarray) -> np.ndarray:
    """(runs,) v shaped to broadcast against the (runs, ...) leaf x."""
    return v.reshape(v.shape + (1,) * (x.ndim - 1))


def own_values(name: str, base: Case, arm: Arm, vehicle=None) -> np.ndarray:
    """(C,) each controller's value of `name` when the sweep leaves it alone.

    Args:
        name: a key of `PARAMS`.
        base: the controllers' cases stacked on a leading axis of C.
        arm: the nominal (unbatched) arm.
        vehicle: the nominal (unbatched) `Vehicle`, for a vehicle parameter.
    """
    param = PARAMS[name]
    count = base.use_fs.shape[0]
    if param.mode == "scale":
        return np.ones(count)
    if param.mode == "add":
        return np.zeros(count)
    target = param.targets[0]
    if param.side in ("plant", "vehicle"):  # one plant for every controller; a vector
        root = arm if param.side == "plant" else vehicle  # field is filled alike
        return np.full(count, float(_get(root, target.partition(".")[2]).flat[0]))
    return np.asarray(_get(base, target), float)


def apply(name: str, cases: Case, arms: Arm | None, v) -> tuple[Case, Arm | None]:
    """Sets parameter `name` to the (runs,) values `v` in batched cases (and plants); a
    vehicle's targets are skipped (`apply_to_plant` sets them too).

    Args:
        name: a key of `PARAMS`.
        cases: `Case` with leaves of leading axis `runs` (NumPy; JAX arrays when `v`
            is one, e.g. traced for a gradient with respect to the values).
        arms: the plants, batched alike (None when no plant parameter is varied).
        v: (runs,) values, cast to the cases' dtype.

    Returns:
        (cases, arms) with the parameter applied.
    """
    cases, arms, _ = apply_to_plant(name, cases, arms, None, v)
    return cases, arms


def apply_to_plant(name: str, cases: Case, arms: Arm | None, vehicles, v):
    """`apply`, and to the batched vehicles (None: a study without one, whose vehicle
    targets are skipped): (cases, arms, vehicles)."""
    param = PARAMS[name]
    xp = jnp if isinstance(v, jax.Array) else np
    v = xp.asarray(v, cases.use_fs.dtype)
    if param.mode == "set":
        update = lambda x: xp.array(xp.broadcast_to(_per_run(v, x), x.shape))
    elif param.mode == "scale":
        update = lambda x: x * _per_run(v, x)
    else:
        update = lambda x: x + _per_run(v, x)
    for target in param.targets:
        if target.startswith("arm."):
            arms = _set(arms, _steps(target.removeprefix("arm.")), update, xp)
        elif target.startswith("vehicle."):
            if vehicles is not None:
                vehicles = _set(vehicles, _steps(target.removeprefix("vehicle.")), update, xp)
        else:
            cases = _set(cases, _steps(target), update, xp)
    return cases, arms, vehicles
