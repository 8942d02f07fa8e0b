"""Worst-case search: gradient ascent over the uncertainty box against random search at
equal compute, resumable, with sensitivities."""

from ..base._enums import SearchMetric as SearchMetric
from ._box import Box as Box
from ._box import uncertainty_box as uncertainty_box
from ._report import agreement as agreement
from ._report import monte_carlo_correlation as monte_carlo_correlation
from ._report import plot_search as plot_search
from ._report import plot_worst_traces as plot_worst_traces
from ._report import worst_case_report as worst_case_report
from ._report import write_worst_cases_csv as write_worst_cases_csv
from ._search import Search as Search
from ._search import SearchProblem as SearchProblem
from ._search import check_search as check_search
from ._search import search_problem as search_problem
from ._search import worst_case_search as worst_case_search

__all__ = [
    "Box",
    "Search",
    "SearchMetric",
    "SearchProblem",
    "agreement",
    "check_search",
    "monte_carlo_correlation",
    "plot_search",
    "plot_worst_traces",
    "search_problem",
    "uncertainty_box",
    "worst_case_report",
    "worst_case_search",
    "write_worst_cases_csv",
]
