"""The `jaxarm` command line: reproduce, sweep, tune, worst-case, export-urdf."""

from __future__ import annotations

import logging
import sys

from ._commands import EXIT_DIVERGED, FLAGS, _enable_x64, _say_error, parse_cases
from ._parser import build_parser

__all__ = ["EXIT_DIVERGED", "build_parser", "entry", "main", "parse_cases"]


class _StderrLines(logging.Handler):
    """The library's log records as plain lines on stderr (the stream of the moment)."""

    def emit(self, record):
        _say_error(self.format(record))


def _log_to_stderr() -> None:
    logger = logging.getLogger("jaxarm")
    if not any(isinstance(h, _StderrLines) for h in logger.handlers):
        logger.addHandler(_StderrLines())
    logger.setLevel(logging.INFO)


def _message(err: ValueError) -> str:
    from ..base._errors import InputError

    if isinstance(err, InputError) and err.parameter in FLAGS:
        return err.named(FLAGS[err.parameter])
    return str(err)


def _use_compile_cache(args) -> None:
    """JAX's persistent compile cache, unless the flag or the environment says off."""
    from ..base._compile import cache_setting, enable_compile_cache

    folder = None if args.no_compile_cache else cache_setting()
    if folder is None:
        return
    try:
        enable_compile_cache(folder)
    except OSError as err:  # a cache that cannot be written is no reason to stop
        logging.getLogger("jaxarm").warning(
            f"warning: compiling without the compile cache: {folder}: {err.strerror or err}"
        )


def main(argv=None) -> int:
    """Runs one command; returns its exit code (see the README: 0, 2, 3, 130, 143)."""
    from ..base import _interrupt

    command = ["jaxarm"]
    try:
        return _run(argv, command)
    except BaseException as err:
        # A stop asked for may surface as another exception: a KeyboardInterrupt raised
        # inside an extension's initialisation comes out as its ImportError.
        if not isinstance(err, KeyboardInterrupt) and _interrupt.received() is None:
            raise
        print(f"\n{command[-1]}: {_interrupt.words()}", file=sys.stderr)
        return _interrupt.exit_code()


def _run(argv, command: list) -> int:
    from ..base import _interrupt

    try:
        with _interrupt.deferred():  # the imports of JAX and NumPy: seconds, not to be broken
            parser = build_parser()
            args, extra = parser.parse_known_args(argv)
            if extra:  # said by the command's parser, not by jaxarm's: it is the command's flag
                parser.commands[args.command].error(f"unrecognized arguments: {' '.join(extra)}")
            command.append(f"jaxarm {args.command}")
            _enable_x64()
        _log_to_stderr()
        from ..base._compile import CompileReport

        _use_compile_cache(args)
        log = logging.getLogger("jaxarm").info
        with CompileReport(log) as report:
            code = args.run(args)
        log(report.summary())
        return code
    except (ValueError, OSError) as err:
        _interrupt.check()  # an error of a run being stopped is no error of its input
        if isinstance(err, ValueError):  # bad input: say what, no traceback
            _say_error(f"{command[-1]}: error: {_message(err)}")
        else:  # a path that cannot be read or written: name it
            where = f"{err.filename}: " if err.filename else ""
            _say_error(f"{command[-1]}: error: {where}{err.strerror or err}")
        return 2


def entry() -> None:
    """The `jaxarm` command: `main`, with SIGINT and SIGTERM taken over before JAX is
    imported (`jaxarm.base._interrupt`), so that either stops it at any moment with 130 or
    143, and a stopped run leaves past the interpreter's teardown."""
    from ..base import _interrupt

    owned = _interrupt.install("jaxarm")
    code = main()
    if owned and _interrupt.received() is not None:
        _interrupt.leave(code)
    sys.exit(code)
