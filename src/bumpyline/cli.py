"""The `bumpyline` command: a thin layer over the library.

Each subcommand parses its options into library calls and prints the result.  Bad input of
any kind ends in one line on stderr and exit status 2, never in a traceback; Ctrl-C ends in
one line and exit status 130, and every run completed before it is kept in the store.

The subcommands live in the ``_cli_*`` modules, each with ``register(subparsers)``; the
parser is built here, from `COMMANDS`, and nothing imports this module back.
"""

from __future__ import annotations

import sys

from . import _cli_dynamics, _cli_figures, _cli_run, _cli_sweep
from ._cli_common import EXIT_INTERRUPTED, EXIT_USAGE, Parser, UsageError
from .scenario import ParameterError

__all__ = ["main", "build_parser", "COMMANDS"]

#: The modules of the subcommands, in the order of `bumpyline --help`.
COMMANDS = (_cli_run, _cli_sweep, _cli_figures, _cli_dynamics)


def build_parser() -> Parser:
    p = Parser(prog="bumpyline", description="A single ball on a bumpy inclined line "
               "(Dippel, Batrouni & Wolf, PRE 1996).")
    sub = p.add_subparsers(dest="command", required=True, parser_class=Parser)
    for module in COMMANDS:
        module.register(sub)
    return p


def main(argv: list[str] | None = None) -> int:
    """Run `bumpyline argv` (default: ``sys.argv[1:]``); return its exit status (never calls
    ``sys.exit``: 0 done, 2 bad input, 130 interrupted)."""
    command = ""
    try:
        try:
            args = build_parser().parse_args(argv)
        except UsageError as exc:
            print(" ".join(str(exc).split()), file=sys.stderr)
            return EXIT_USAGE
        except SystemExit as exc:  # --help and --version print, then argparse exits
            return exc.code if isinstance(exc.code, int) else EXIT_USAGE
        command = args.command
        return args.func(args)
    except (ParameterError, OSError) as exc:
        text = " ".join(str(exc).split())  # one line, whatever the message holds
        print(f"bumpyline {command}: error: {text}", file=sys.stderr)
        return EXIT_USAGE
    except MemoryError:
        print(f"bumpyline {command}: error: out of memory; every run completed is kept in the "
              "store (if any). Ask for less at once (fewer line balls, a shorter max_time, "
              "fewer workers).", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        where = f"bumpyline {command}" if command else "bumpyline"
        print(f"{where}: interrupted; every run completed is kept in the store (if any); run "
              "the same command again to resume.", file=sys.stderr)
        return EXIT_INTERRUPTED


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
