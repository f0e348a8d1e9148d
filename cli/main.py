"""``rtc``'s entry: parse, run one command, turn every failure into one line.

Contract
--------
* exit 0 on success; on bad input exit 2 (usage) or 1 (anything else) with
  exactly **one** line ``rtc: error: <reason>`` on stderr — never a
  traceback for a user error (RTCError, argparse errors, OSError);
* outputs are atomic (``terrain_model.atomic``): an existing output is
  refused unless ``--overwrite``; an interrupted or failed command leaves
  neither a temporary file nor a partial output (Ctrl-C exits 130);
* an unexpected exception is a bug: still one line, with its type (set
  ``RTC_TRACEBACK=1`` for the traceback).
"""

from __future__ import annotations

import os
import sys

from .args import EXIT_ERROR, EXIT_INTERRUPTED, EXIT_USAGE, PROG, Parser, UsageError
from .commands import COMMANDS

__all__ = ["build_parser", "main"]


def build_parser(commands=COMMANDS) -> Parser:
    """The parser with one sub-parser per :class:`~.commands.Command` of ``commands``."""
    names = [c.name for c in commands]
    if len(set(names)) != len(names):
        raise ValueError(f"duplicate command names in {names}")
    parser = Parser(prog=PROG, description="RTC Terrain from the command line.")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=Parser)
    sub.required = True
    for c in commands:
        kwargs = {"description": c.description or c.help}
        if c.help is not None:
            kwargs["help"] = c.help
        p = sub.add_parser(c.name, **kwargs)
        c.add_arguments(p)
        p.set_defaults(run=c.run)
    return parser


def _one_line(exc) -> str:
    text = " ".join(str(exc).split())
    return text or exc.__class__.__name__


def main(argv=None, commands=COMMANDS) -> int:
    """Run the command line; returns the exit status (never raises for user errors)."""
    from ..terrain_model.errors import RTCError

    if argv is None:
        argv = sys.argv[1:]
    try:
        args = build_parser(commands).parse_args(list(argv))
        return int(args.run(args) or 0)
    except SystemExit as exc:                  # --help / --version
        return exc.code if isinstance(exc.code, int) else 0
    except UsageError as exc:
        print(f"{PROG}: error: {_one_line(exc)}", file=sys.stderr, flush=True)
        return EXIT_USAGE
    except (RTCError, OSError) as exc:
        print(f"{PROG}: error: {_one_line(exc)}", file=sys.stderr, flush=True)
        return EXIT_ERROR
    except KeyboardInterrupt:
        print(f"{PROG}: error: interrupted; no output written", file=sys.stderr, flush=True)
        return EXIT_INTERRUPTED
    except Exception as exc:  # noqa: BLE001 - a bug: still one line, with its type
        if os.environ.get("RTC_TRACEBACK"):
            raise
        print(f"{PROG}: error: internal error: {exc.__class__.__name__}: {_one_line(exc)} "
              "(set RTC_TRACEBACK=1 for the traceback)", file=sys.stderr, flush=True)
        return EXIT_ERROR
