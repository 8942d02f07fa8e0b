"""The uncertainty model every study shares: the sweepable parameters (`PARAMS`), their
distributions, the study config (`SweepConfig`) and the per-variant draws and batches."""

from ._config import SweepConfig as SweepConfig
from ._config import load_sweep_config as load_sweep_config
from ._config import parse_sweep_config as parse_sweep_config
from ._distributions import Distribution as Distribution
from ._params import PARAMS as PARAMS
from ._params import Param as Param
from ._variants import VariantBatch as VariantBatch
from ._variants import Variants as Variants
from ._variants import make_variants as make_variants
from ._variants import run_values as run_values
from ._variants import sample_variants as sample_variants
from ._variants import variant_batch as variant_batch

__all__ = [
    "Distribution",
    "PARAMS",
    "Param",
    "SweepConfig",
    "VariantBatch",
    "Variants",
    "load_sweep_config",
    "make_variants",
    "parse_sweep_config",
    "run_values",
    "sample_variants",
    "variant_batch",
]
