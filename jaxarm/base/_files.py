"""Reading the user's input files, with one kind of error for every way they go wrong."""

from __future__ import annotations

from collections.abc import Callable


def read_file(path: str, what: str, load: Callable, *, binary: bool = False, errors=()):
    """`load(f)` of the open file at `path`, or a one-line ValueError naming the file.

    Args:
        path: the file.
        what: what it should be, for messages ("sweep config (TOML)", "JSON gains file").
        load: reads the open file (`tomllib.load`, `json.load`).
        binary: open it in binary mode (tomllib needs it).
        errors: the exception types `load` raises for a malformed file.
    """
    try:
        with open(path, "rb" if binary else "r") as f:
            return load(f)
    except FileNotFoundError:
        raise ValueError(f"no {what} at {path!r}") from None
    except IsADirectoryError:
        raise ValueError(f"{path} is a folder, not a {what}") from None
    except (OSError, UnicodeDecodeError, *errors) as err:
        raise ValueError(f"{path}: not a readable {what} ({err})") from None


def read_toml(path: str, what: str, parse: Callable):
    """`parse(data, path)` of the TOML file at `path`; every error names the file."""
    import tomllib

    data = read_file(path, f"{what} (TOML)", tomllib.load, binary=True,
                     errors=(tomllib.TOMLDecodeError,))  # fmt: skip
    try:
        return parse(data, path)
    except ValueError as err:
        raise ValueError(f"{path}: {err}") from None
