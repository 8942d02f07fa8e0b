"""`InputError`: bad input, naming the parameter it came in by."""

from __future__ import annotations


class InputError(ValueError):
    """A bad value of a named parameter.

    The message starts with the parameter's name ("seeds must be a positive integer, got
    0"); a front end that takes the value under another name (the command line's
    `--seeds`) says `error.named("--seeds")` instead.
    """

    def __init__(self, parameter: str, problem: str):
        super().__init__(f"{parameter} {problem}")
        self.parameter = parameter
        self.problem = problem

    def named(self, name: str) -> str:
        return f"{name} {self.problem}"
