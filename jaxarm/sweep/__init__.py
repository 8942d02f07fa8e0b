"""Monte-Carlo robustness sweeps: chunks sharded over every device and process, resumable."""

from ..variants._config import SweepConfig as SweepConfig
from ..variants._config import load_sweep_config as load_sweep_config
from ..variants._config import parse_sweep_config as parse_sweep_config
from ._chunks import PreparedChunk as PreparedChunk
from ._chunks import prepare_chunk as prepare_chunk
from ._chunks import run_chunk as run_chunk
from ._sweep import SweepResult as SweepResult
from ._sweep import run_sweep as run_sweep

__all__ = [
    "PreparedChunk",
    "SweepConfig",
    "SweepResult",
    "load_sweep_config",
    "parse_sweep_config",
    "prepare_chunk",
    "run_chunk",
    "run_sweep",
]
