"""The controllers: cases and gains (Tables 2 and 3), the loop state, the surfaces and laws,
the wavelet network."""

from ._cases import CASE_NAMES as CASE_NAMES
from ._cases import GAIN_DOMAINS as GAIN_DOMAINS
from ._cases import PAPER_TABLE3 as PAPER_TABLE3
from ._cases import TABLE2 as TABLE2
from ._cases import Case as Case
from ._cases import Disturbance as Disturbance
from ._cases import Gains as Gains
from ._cases import Nominal as Nominal
from ._cases import TunedGains as TunedGains
from ._cases import check_case as check_case
from ._cases import gains_for as gains_for
from ._cases import make_gains as make_gains
from ._cases import paper_case as paper_case
from ._cases import paper_cases as paper_cases
from ._laws import AdaptiveRates as AdaptiveRates
from ._laws import Surface as Surface
from ._laws import adaptive_rates as adaptive_rates
from ._laws import control_torque as control_torque
from ._laws import surface as surface
from ._stack import stack as stack
from ._stack import unstack as unstack
from ._state import LoopState as LoopState
from ._wavelet import Wavelet as Wavelet
from ._wavelet import adaptation as adaptation

__all__ = [
    "AdaptiveRates",
    "CASE_NAMES",
    "Case",
    "Disturbance",
    "GAIN_DOMAINS",
    "Gains",
    "LoopState",
    "Nominal",
    "PAPER_TABLE3",
    "Surface",
    "TABLE2",
    "TunedGains",
    "Wavelet",
    "adaptation",
    "adaptive_rates",
    "check_case",
    "control_torque",
    "gains_for",
    "make_gains",
    "paper_case",
    "paper_cases",
    "stack",
    "surface",
    "unstack",
]
