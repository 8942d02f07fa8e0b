"""Gain tuning by gradient through the closed-loop rollout, with optax."""

from ._config import TuneConfig as TuneConfig
from ._config import load_tune_config as load_tune_config
from ._config import parse_tune_config as parse_tune_config
from ._config import tuning_config as tuning_config
from ._config import tuning_problem as tuning_problem
from ._gains_file import load_gains as load_gains
from ._gains_file import save_gains as save_gains
from ._report import compare_gains as compare_gains
from ._report import plot_loss as plot_loss
from ._report import tune_report as tune_report
from ._station import STATION_GAINS as STATION_GAINS
from ._station import VehicleGains as VehicleGains
from ._tune import TUNABLE_GAINS as TUNABLE_GAINS
from ._tune import LossScale as LossScale
from ._tune import LossWeights as LossWeights
from ._tune import TuneHistory as TuneHistory
from ._tune import TuneProblem as TuneProblem
from ._tune import batch_metrics as batch_metrics
from ._tune import check_movable as check_movable
from ._tune import gain_scales as gain_scales
from ._tune import gains_to_raw as gains_to_raw
from ._tune import make_optimizer as make_optimizer
from ._tune import raw_to_gains as raw_to_gains
from ._tune import rollout_loss as rollout_loss
from ._tune import tune as tune

__all__ = [
    "LossScale",
    "LossWeights",
    "STATION_GAINS",
    "TUNABLE_GAINS",
    "TuneConfig",
    "TuneHistory",
    "TuneProblem",
    "VehicleGains",
    "batch_metrics",
    "check_movable",
    "compare_gains",
    "gain_scales",
    "gains_to_raw",
    "load_gains",
    "load_tune_config",
    "make_optimizer",
    "parse_tune_config",
    "plot_loss",
    "raw_to_gains",
    "rollout_loss",
    "save_gains",
    "tune",
    "tune_report",
    "tuning_config",
    "tuning_problem",
]
