"""Every mode of jaxarm, one enum per kind.

Each is a `StrEnum`: its members equal their strings, so `SimConfig(dynamics="autodiff")`
and `SimConfig(dynamics=Dynamics.AUTODIFF)` are the same static setting (same hash, same
compiled program). `parse` turns a user's string into a member, or refuses it in one
line that names the setting and the choices.
"""

from __future__ import annotations

import enum
from typing import TypeVar

E = TypeVar("E", bound=enum.StrEnum)


class Dynamics(enum.StrEnum):
    """Which implementation of the plant a closed loop runs."""

    RECURSIVE = "recursive"  # spatial recursions (`jaxarm.plant_terms`), the default
    AUTODIFF = "autodiff"  # the slower oracle (`jaxarm.oracle.plant_terms`)


class Integrator(enum.StrEnum):
    """How the closed loop is integrated in time: the names of the solvers (each solver,
    its order and properties: `jaxarm.sim.solvers.solver_for`)."""

    RK4 = "rk4"  # classical Runge-Kutta at the fixed `SimConfig.step`
    ROS2 = "ros2"  # linearly implicit Rosenbrock-W, order 2, velocity feedback implicit
    BOSH3 = "bosh3"  # Bogacki-Shampine 3(2), step size set per variant by accuracy
    DOPRI5 = "dopri5"  # Dormand-Prince 5(4), step size set per variant by accuracy
    # ROS2 with its embedded first-order solution, step size set per variant by accuracy
    ROS2_ADAPTIVE = "ros2-adaptive"
    # Shampine and Reichelt's Rosenbrock23 (ode23s): L-stable, a third-order error estimate
    ROSENBROCK23 = "rosenbrock23"


class ArmModel(enum.StrEnum):
    """What the arm's controller's model knows of the vehicle it rides on."""

    FIXED_BASE = "fixed-base"  # the fixed-base arm in still water: the vehicle unknown
    VEHICLE_AWARE = "vehicle-aware"  # adds the vehicle's effect on the joints, measured


class VehicleHull(enum.StrEnum):
    """The example hulls a study config names (`jaxarm.vehicle`), each with its thrusters."""

    WORK_CLASS = "work-class"  # heavy_vehicle_for_paper_arm + heavy_vehicle_thrusters
    BLUEROV2_HEAVY = "bluerov2-heavy"  # bluerov2_heavy + bluerov2_heavy_thrusters


class VehicleMotion(enum.StrEnum):
    """Whether the arm's vehicle moves."""

    FREE = "free"  # under its own dynamics, its thrusters and station keeping
    HELD = "held"  # ideally still at its start pose: the arm on a fixed base


class TimeLaw(enum.StrEnum):
    """How the path's arc length is traversed in time."""

    QUINTIC = "quintic"  # 10τ³ - 15τ⁴ + 6τ⁵: C², at rest at both ends
    LINEAR = "linear"  # constant speed


class AddedMassModel(enum.StrEnum):
    """How the added mass's velocity terms are read (both share M_A(q))."""

    LAGRANGIAN = "lagrangian"  # the fluid's kinetic energy in the Lagrangian: energy-consistent
    MORISON = "morison"  # Morison's force on the normal acceleration of each strip


class PidSurface(enum.StrEnum):
    """How case 2's PID surface, Eq. (36), is read."""

    INTEGRAL = "integral"  # Eq. (9) with α₁ = α₂ = 1 and no outer integral (the default)
    LITERAL = "literal"  # Eq. (36) as printed


class Schedule(enum.StrEnum):
    """The learning-rate schedule of gain tuning."""

    CONSTANT = "constant"
    COSINE = "cosine"


class ParamMode(enum.StrEnum):
    """How a sweep parameter's value is applied to its target."""

    SET = "set"
    SCALE = "scale"
    ADD = "add"


class SearchMetric(enum.StrEnum):
    """The metrics a worst-case search can maximise."""

    MAX_ERROR_AFTER_ONSET = "max_error_after_onset"
    E_T = "e_t"
    E_F = "e_f"
    PEAK_TORQUE = "peak_torque"


def choices(kind: type[enum.StrEnum]) -> str:
    """The members' strings, for messages: "quintic, linear"."""
    return ", ".join(member.value for member in kind)


def parse(kind: type[E], value, where: str) -> E:
    """`value` as a member of `kind`, or a one-line ValueError naming `where`."""
    try:
        return kind(value)
    except ValueError:
        raise ValueError(f"{where} must be one of {choices(kind)}, got {value!r}") from None
