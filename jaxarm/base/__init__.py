"""The base layer: compiling, dtypes, domains, memory budgets, smooth functions and the enums of
every mode."""

from ._compile import CPU_COMPILER_OPTIONS as CPU_COMPILER_OPTIONS
from ._compile import CompileReport as CompileReport
from ._compile import compiler_options as compiler_options
from ._compile import default_cache_dir as default_cache_dir
from ._compile import enable_compile_cache as enable_compile_cache
from ._domain import Domain as Domain
from ._dtypes import float_dtype as float_dtype
from ._enums import AddedMassModel as AddedMassModel
from ._enums import Dynamics as Dynamics
from ._enums import Integrator as Integrator
from ._enums import ParamMode as ParamMode
from ._enums import PidSurface as PidSurface
from ._enums import Schedule as Schedule
from ._enums import SearchMetric as SearchMetric
from ._enums import TimeLaw as TimeLaw
from ._errors import InputError as InputError
from ._smooth import Smoothing as Smoothing

__all__ = [
    "AddedMassModel",
    "CPU_COMPILER_OPTIONS",
    "CompileReport",
    "Domain",
    "Dynamics",
    "InputError",
    "Integrator",
    "ParamMode",
    "PidSurface",
    "Schedule",
    "SearchMetric",
    "Smoothing",
    "TimeLaw",
    "compiler_options",
    "default_cache_dir",
    "enable_compile_cache",
    "float_dtype",
]
