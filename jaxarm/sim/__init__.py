"""The closed loop: its static settings, the path and reference, the solvers
(`jaxarm.sim.solvers`), `simulate`, metrics and progress."""

from . import solvers as solvers
from ._batch import simulate_batch as simulate_batch
from ._closed_loop import PROGRESS_EVERY as PROGRESS_EVERY
from ._closed_loop import Rollout as Rollout
from ._closed_loop import initial_state as initial_state
from ._closed_loop import loop_dynamics as loop_dynamics
from ._closed_loop import simulate as simulate
from ._closed_loop import simulate_jit as simulate_jit
from ._closed_loop import vmap_simulate as vmap_simulate
from ._config import SimConfig as SimConfig
from ._interpolate import desired_at as desired_at
from ._metrics import METRIC_COLUMNS as METRIC_COLUMNS
from ._metrics import Metrics as Metrics
from ._metrics import Records as Records
from ._path import PAPER_INITIAL_GUESS_DEG as PAPER_INITIAL_GUESS_DEG
from ._path import PAPER_INITIAL_POSITION as PAPER_INITIAL_POSITION
from ._path import PAPER_ORIENTATION as PAPER_ORIENTATION
from ._path import Desired as Desired
from ._path import Reference as Reference
from ._path import desired_motion as desired_motion
from ._path import ik_tolerance as ik_tolerance
from ._path import initial_configuration as initial_configuration
from ._path import make_reference as make_reference
from ._progress import Progress as Progress
from ._progress import ProgressChannel as ProgressChannel
from ._progress import progress_channel as progress_channel
from ._reach import check_reach as check_reach
from ._segments import Path as Path
from ._segments import make_path as make_path
from ._segments import paper_path as paper_path
from ._uvms_loop import UvmsConfig as UvmsConfig
from ._uvms_loop import UvmsState as UvmsState
from ._uvms_loop import simulate_uvms as simulate_uvms
from ._uvms_loop import simulate_uvms_batch as simulate_uvms_batch
from ._uvms_loop import uvms_field as uvms_field
from ._uvms_loop import vmap_simulate_uvms as vmap_simulate_uvms
from ._uvms_metrics import VEHICLE_COLUMNS as VEHICLE_COLUMNS
from ._uvms_metrics import UvmsMetrics as UvmsMetrics
from ._uvms_metrics import UvmsRecords as UvmsRecords
from ._uvms_metrics import UvmsRollout as UvmsRollout
from ._uvms_setup import station_gains_for as station_gains_for
from ._uvms_setup import trimmed_vehicle as trimmed_vehicle
from ._vehicle_config import StationConfig as StationConfig
from ._vehicle_loop import StationRollout as StationRollout
from ._vehicle_loop import VehicleLoopState as VehicleLoopState
from ._vehicle_loop import simulate_station_keeping as simulate_station_keeping
from ._vehicle_loop import simulate_station_keeping_batch as simulate_station_keeping_batch
from ._vehicle_loop import station_keeping_field as station_keeping_field
from ._vehicle_loop import station_keeping_program as station_keeping_program
from ._vehicle_metrics import StationMetrics as StationMetrics
from ._vehicle_metrics import StationRecords as StationRecords
from .solvers import rk4_step as rk4_step

__all__ = [
    "Desired",
    "METRIC_COLUMNS",
    "Metrics",
    "PAPER_INITIAL_GUESS_DEG",
    "PAPER_INITIAL_POSITION",
    "PAPER_ORIENTATION",
    "PROGRESS_EVERY",
    "Path",
    "Progress",
    "ProgressChannel",
    "Records",
    "Reference",
    "Rollout",
    "SimConfig",
    "StationConfig",
    "StationMetrics",
    "StationRecords",
    "StationRollout",
    "UvmsConfig",
    "UvmsMetrics",
    "UvmsRecords",
    "UvmsRollout",
    "UvmsState",
    "VEHICLE_COLUMNS",
    "VehicleLoopState",
    "check_reach",
    "desired_at",
    "desired_motion",
    "ik_tolerance",
    "initial_configuration",
    "initial_state",
    "loop_dynamics",
    "make_path",
    "make_reference",
    "paper_path",
    "progress_channel",
    "rk4_step",
    "simulate",
    "simulate_batch",
    "simulate_jit",
    "simulate_station_keeping",
    "simulate_station_keeping_batch",
    "simulate_uvms",
    "simulate_uvms_batch",
    "solvers",
    "station_gains_for",
    "station_keeping_field",
    "station_keeping_program",
    "trimmed_vehicle",
    "uvms_field",
    "vmap_simulate",
    "vmap_simulate_uvms",
]
