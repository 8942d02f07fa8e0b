"""The paper's study: its five cases, Table 3 and the figures (`jaxarm reproduce`)."""

from ._reproduce import REPRODUCE_INTEGRATION as REPRODUCE_INTEGRATION
from ._reproduce import RUN_NAMES as RUN_NAMES
from ._reproduce import reproduce as reproduce
from ._reproduce import run_cases as run_cases
from ._tables import LITERAL as LITERAL
from ._tables import CaseRuns as CaseRuns
from ._tables import findings as findings
from ._tables import table_rows as table_rows
from ._tables import write_tables as write_tables

__all__ = [
    "CaseRuns",
    "LITERAL",
    "REPRODUCE_INTEGRATION",
    "RUN_NAMES",
    "findings",
    "reproduce",
    "run_cases",
    "table_rows",
    "write_tables",
]
