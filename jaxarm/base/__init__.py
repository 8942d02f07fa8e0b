"""The base layer: dtypes, domains, memory budgets, smooth functions and the enums of every mode."""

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
    "float_dtype",
]
