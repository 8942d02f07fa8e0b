"""jaxarm: a differentiable, batched simulator of underwater manipulators under adaptive
sliding-mode control, in JAX.

`import jaxarm as ja` gives the core: the arm and its plant (`jaxarm.physics`), the
controllers and the paper's cases (`jaxarm.control`), and the closed loop
(`jaxarm.sim`). The studies have namespaces of their own: `jaxarm.sweep`,
`jaxarm.tuning`, `jaxarm.worst_case` and `jaxarm.paper` (`reproduce`), over the shared
uncertainty model `jaxarm.variants` and the files and figures of `jaxarm.io`;
`jaxarm.oracle` is the slower plant kept as the tests' reference.

Importing jaxarm changes nothing global: float64 is switched on by you
(`jax.config.update("jax_enable_x64", True)`), and no matplotlib backend is chosen.
"""

import importlib
import importlib.metadata
from typing import TYPE_CHECKING as _TYPE_CHECKING

if _TYPE_CHECKING:  # for type checkers and editors; at run time each name loads on first use
    from . import base as base
    from . import control as control
    from . import io as io
    from . import oracle as oracle
    from . import paper as paper
    from . import physics as physics
    from . import sim as sim
    from . import sweep as sweep
    from . import tuning as tuning
    from . import variants as variants
    from . import worst_case as worst_case
    from .base import AddedMassModel as AddedMassModel
    from .base import Domain as Domain
    from .base import Dynamics as Dynamics
    from .base import Integrator as Integrator
    from .base import PidSurface as PidSurface
    from .base import Smoothing as Smoothing
    from .base import TimeLaw as TimeLaw
    from .base import enable_compile_cache as enable_compile_cache
    from .control import CASE_NAMES as CASE_NAMES
    from .control import GAIN_DOMAINS as GAIN_DOMAINS
    from .control import PAPER_TABLE3 as PAPER_TABLE3
    from .control import TABLE2 as TABLE2
    from .control import AdaptiveRates as AdaptiveRates
    from .control import Case as Case
    from .control import Disturbance as Disturbance
    from .control import Gains as Gains
    from .control import LoopState as LoopState
    from .control import Nominal as Nominal
    from .control import Surface as Surface
    from .control import TunedGains as TunedGains
    from .control import Wavelet as Wavelet
    from .control import adaptive_rates as adaptive_rates
    from .control import control_torque as control_torque
    from .control import gains_for as gains_for
    from .control import make_gains as make_gains
    from .control import paper_case as paper_case
    from .control import paper_cases as paper_cases
    from .control import stack as stack
    from .control import surface as surface
    from .control import unstack as unstack
    from .physics import Arm as Arm
    from .physics import Cylinder as Cylinder
    from .physics import IKResult as IKResult
    from .physics import LinkInertia as LinkInertia
    from .physics import PlantTerms as PlantTerms
    from .physics import SpatialArm as SpatialArm
    from .physics import added_mass_matrix as added_mass_matrix
    from .physics import added_mass_velocity_torque as added_mass_velocity_torque
    from .physics import buoyancy_torque as buoyancy_torque
    from .physics import coriolis_matrix as coriolis_matrix
    from .physics import coriolis_product as coriolis_product
    from .physics import current_at as current_at
    from .physics import dh_placements as dh_placements
    from .physics import drag_torque as drag_torque
    from .physics import forward_dynamics as forward_dynamics
    from .physics import forward_kinematics as forward_kinematics
    from .physics import geometric_jacobian as geometric_jacobian
    from .physics import gravity as gravity
    from .physics import hydrodynamic_torque as hydrodynamic_torque
    from .physics import inverse_kinematics as inverse_kinematics
    from .physics import jacobian_dot_qdot as jacobian_dot_qdot
    from .physics import link_frames as link_frames
    from .physics import link_inertia as link_inertia
    from .physics import load_urdf as load_urdf
    from .physics import make_arm as make_arm
    from .physics import mass_matrix as mass_matrix
    from .physics import paper_arm as paper_arm
    from .physics import plant_terms as plant_terms
    from .physics import pose_matrix as pose_matrix
    from .physics import position_jacobian as position_jacobian
    from .physics import spatial_arm as spatial_arm
    from .physics import to_urdf as to_urdf
    from .sim import METRIC_COLUMNS as METRIC_COLUMNS
    from .sim import PAPER_INITIAL_GUESS_DEG as PAPER_INITIAL_GUESS_DEG
    from .sim import PAPER_INITIAL_POSITION as PAPER_INITIAL_POSITION
    from .sim import PAPER_ORIENTATION as PAPER_ORIENTATION
    from .sim import Desired as Desired
    from .sim import Metrics as Metrics
    from .sim import Path as Path
    from .sim import Progress as Progress
    from .sim import Records as Records
    from .sim import Reference as Reference
    from .sim import Rollout as Rollout
    from .sim import SimConfig as SimConfig
    from .sim import desired_motion as desired_motion
    from .sim import initial_configuration as initial_configuration
    from .sim import initial_state as initial_state
    from .sim import loop_dynamics as loop_dynamics
    from .sim import make_path as make_path
    from .sim import make_reference as make_reference
    from .sim import paper_path as paper_path
    from .sim import rk4_step as rk4_step
    from .sim import simulate as simulate
    from .sim import simulate_batch as simulate_batch
    from .sim import simulate_jit as simulate_jit
    from .sim import vmap_simulate as vmap_simulate

# Every public name loads on first use (PEP 562), so that `import jaxarm` imports no JAX until
# something needs it: the CLI installs its signal handlers before the seconds JAX takes to
# import. name -> the subpackage it comes from.
_SUBPACKAGES = (
    "base",
    "control",
    "io",
    "oracle",
    "paper",
    "physics",
    "sim",
    "sweep",
    "tuning",
    "variants",
    "worst_case",
)
_EXPORTS = {
    "base": (
        "AddedMassModel",
        "Domain",
        "Dynamics",
        "Integrator",
        "PidSurface",
        "Smoothing",
        "TimeLaw",
        "enable_compile_cache",
    ),
    "control": (
        "CASE_NAMES",
        "GAIN_DOMAINS",
        "PAPER_TABLE3",
        "TABLE2",
        "AdaptiveRates",
        "Case",
        "Disturbance",
        "Gains",
        "LoopState",
        "Nominal",
        "Surface",
        "TunedGains",
        "Wavelet",
        "adaptive_rates",
        "control_torque",
        "gains_for",
        "make_gains",
        "paper_case",
        "paper_cases",
        "stack",
        "surface",
        "unstack",
    ),
    "physics": (
        "Arm",
        "Cylinder",
        "IKResult",
        "LinkInertia",
        "PlantTerms",
        "SpatialArm",
        "added_mass_matrix",
        "added_mass_velocity_torque",
        "buoyancy_torque",
        "coriolis_matrix",
        "coriolis_product",
        "current_at",
        "dh_placements",
        "drag_torque",
        "forward_dynamics",
        "forward_kinematics",
        "geometric_jacobian",
        "gravity",
        "hydrodynamic_torque",
        "inverse_kinematics",
        "jacobian_dot_qdot",
        "link_frames",
        "link_inertia",
        "load_urdf",
        "make_arm",
        "mass_matrix",
        "paper_arm",
        "plant_terms",
        "pose_matrix",
        "position_jacobian",
        "spatial_arm",
        "to_urdf",
    ),
    "sim": (
        "METRIC_COLUMNS",
        "PAPER_INITIAL_GUESS_DEG",
        "PAPER_INITIAL_POSITION",
        "PAPER_ORIENTATION",
        "Desired",
        "Metrics",
        "Path",
        "Progress",
        "Records",
        "Reference",
        "Rollout",
        "SimConfig",
        "desired_motion",
        "initial_configuration",
        "initial_state",
        "loop_dynamics",
        "make_path",
        "make_reference",
        "paper_path",
        "rk4_step",
        "simulate",
        "simulate_batch",
        "simulate_jit",
        "vmap_simulate",
    ),
}
_HOME = {name: module for module, names in _EXPORTS.items() for name in names}

__version__ = importlib.metadata.version("jaxarm")

__all__ = [
    "AdaptiveRates",
    "AddedMassModel",
    "Arm",
    "Cylinder",
    "current_at",
    "CASE_NAMES",
    "Case",
    "Desired",
    "Disturbance",
    "Domain",
    "Dynamics",
    "GAIN_DOMAINS",
    "Gains",
    "IKResult",
    "Integrator",
    "LinkInertia",
    "LoopState",
    "METRIC_COLUMNS",
    "Metrics",
    "Nominal",
    "PAPER_INITIAL_GUESS_DEG",
    "PAPER_INITIAL_POSITION",
    "PAPER_ORIENTATION",
    "PAPER_TABLE3",
    "Path",
    "PidSurface",
    "PlantTerms",
    "Progress",
    "Records",
    "Reference",
    "Rollout",
    "SimConfig",
    "Smoothing",
    "SpatialArm",
    "Surface",
    "TABLE2",
    "TimeLaw",
    "TunedGains",
    "Wavelet",
    "__version__",
    "adaptive_rates",
    "added_mass_matrix",
    "added_mass_velocity_torque",
    "base",
    "buoyancy_torque",
    "control",
    "control_torque",
    "coriolis_matrix",
    "coriolis_product",
    "dh_placements",
    "desired_motion",
    "drag_torque",
    "enable_compile_cache",
    "forward_dynamics",
    "forward_kinematics",
    "gains_for",
    "geometric_jacobian",
    "gravity",
    "hydrodynamic_torque",
    "initial_configuration",
    "initial_state",
    "inverse_kinematics",
    "io",
    "jacobian_dot_qdot",
    "link_frames",
    "link_inertia",
    "load_urdf",
    "loop_dynamics",
    "make_arm",
    "make_gains",
    "make_path",
    "make_reference",
    "mass_matrix",
    "oracle",
    "paper",
    "paper_arm",
    "paper_case",
    "paper_cases",
    "paper_path",
    "physics",
    "plant_terms",
    "pose_matrix",
    "position_jacobian",
    "rk4_step",
    "sim",
    "simulate",
    "simulate_batch",
    "simulate_jit",
    "spatial_arm",
    "stack",
    "surface",
    "sweep",
    "to_urdf",
    "tuning",
    "unstack",
    "variants",
    "vmap_simulate",
    "worst_case",
]


def __getattr__(name: str):
    if name in _SUBPACKAGES:
        value = importlib.import_module(f"jaxarm.{name}")
    elif name in _HOME:
        value = getattr(importlib.import_module(f"jaxarm.{_HOME[name]}"), name)
    else:
        raise AttributeError(f"module 'jaxarm' has no attribute {name!r}")
    globals()[name] = value  # loaded once
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
