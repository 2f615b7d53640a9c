"""The ``lmslam`` command. Each subcommand lives in its own module with a ``register(subparsers)``
function that only builds its argparse parser (no heavy imports), so ``lmslam --help`` is instant."""

from __future__ import annotations

import argparse
import importlib
import os
import sys
import typing
import warnings

from lmslam.errors import (
    LmslamError,
    LmslamWarning,
    ignore_further_interrupts,
    interrupted,
    print_error,
    sigterm_as_interrupt,
)

#: Subcommand modules, in the order ``--help`` lists them.
COMMANDS = ("replay", "world", "simulate", "consistency", "learn", "evaluate", "policy")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="lmslam",
        description="Landmark SLAM with unknown data association, and learned marker deployment.",
        epilog="environment variables: LMSLAM_DATA, the data folder (the one holding maps/); "
        "LMSLAM_ENVIRONMENTS, TOML files of environment tables of your own (docs/usage.md); "
        "LMSLAM_TRACEBACK=1, a traceback before the one-line error (for a bug in your own policy or method)",
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name in COMMANDS:
        importlib.import_module(f"lmslam.cli.{name}").register(sub)
    _point_to_own_usage(parser)
    return parser


def _point_to_own_usage(parser: argparse.ArgumentParser) -> None:
    """Each (sub)command's parser as the default ``usage_of`` of what it parses, the innermost's winning:
    an option it does not know is then told with its own usage line, not the top-level one."""
    parser.set_defaults(usage_of=parser)
    for action in parser._actions:  # argparse has no public way to the subcommands' parsers
        if isinstance(action, argparse._SubParsersAction):
            for sub in action.choices.values():
                _point_to_own_usage(sub)


def _format_warning(message, category, filename, lineno, line=None):  # type: ignore[no-untyped-def]
    """The toolkit's own warnings as one line, like its errors; others as Python prints them."""
    if issubclass(category, LmslamWarning):
        return f"lmslam: warning: {message}\n"
    return _python_format_warning(message, category, filename, lineno, line)


_python_format_warning = warnings.formatwarning


class _StdoutOutlivingItsReader:
    """stdout while a command runs: once its reader has gone away (`| head`), the rest of what the command
    prints goes to /dev/null and the command goes on to write its files (``--json``, ``--plot``), which it
    lost when the broken pipe stopped it at the first print after; it then exits 1, its printout lost."""

    def __init__(self, stream: typing.TextIO) -> None:
        self._stream = stream
        self.reader_gone = False

    def write(self, text: str) -> int:
        try:
            return self._stream.write(text)
        except BrokenPipeError:
            self._to_devnull()
            return len(text)

    def flush(self) -> None:
        try:
            self._stream.flush()
        except BrokenPipeError:
            self._to_devnull()

    def _to_devnull(self) -> None:
        self.reader_gone = True
        os.dup2(os.open(os.devnull, os.O_WRONLY), self._stream.fileno())  # and its buffer with it

    def __getattr__(self, name: str) -> typing.Any:
        return getattr(self._stream, name)


def main(argv: list[str] | None = None) -> int:
    stdout = sys.stdout
    sys.stdout = wrapped = _StdoutOutlivingItsReader(stdout)  # type: ignore[assignment]
    try:
        code = _run(argv)
        wrapped.flush()  # what is still buffered, before exit's flush would meet the broken pipe
        return 1 if wrapped.reader_gone and code == 0 else code
    finally:
        sys.stdout = stdout


def _run(argv: list[str] | None) -> int:
    args, unknown = build_parser().parse_known_args(argv)
    if unknown:
        args.usage_of.error(f"unrecognized arguments: {' '.join(unknown)}")
    warnings.formatwarning = _format_warning
    try:
        with sigterm_as_interrupt():
            return int(args.func(args) or 0)
    except LmslamError as err:
        print_error(err)
        return 2
    except MemoryError as err:  # e.g. manhattan-1000: an environment too large to build, not a bug
        what = f" ({err})" if str(err) else ""
        hint = "a smaller environment or map, or fewer --workers where the command has them"
        print(f"lmslam: error: out of memory{what}; try {hint}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as err:  # Ctrl-C, or SIGTERM: a killed run resumes (learn --resume)
        if argv is None:  # the process's own command line (called with an argv, the caller's handler stays)
            ignore_further_interrupts()
        what, code = interrupted(err)
        print(f"lmslam: {what}", file=sys.stderr)
        return code
    except BrokenPipeError:  # a write to the reader that went away past the wrapper above: stop quietly
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())  # no second error at exit's flush
        return 1
    except OSError as err:  # a file the command could not write or read (the message names it)
        print_error(err)
        return 2


if __name__ == "__main__":
    sys.exit(main())
