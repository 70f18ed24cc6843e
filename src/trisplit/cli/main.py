"""The ``trisplit`` command: one module per subcommand (:mod:`trisplit.cli.run`,
``figures``, ``reproduce``, ``export``, ``validate``, ``sweep``, ``compare``).

Errors a user can cause print one line on stderr and exit with status 2;
the library never prints or exits.
"""

from __future__ import annotations

import argparse
import sys

from trisplit.cli import compare, export, figures, reproduce, run, sweep, validate
from trisplit.cli._common import Parser
from trisplit.errors import TrisplitError

__all__ = ["main", "build_parser"]

SUBCOMMANDS = (run, compare, sweep, export, validate, figures, reproduce)


def build_parser() -> argparse.ArgumentParser:
    """The ``trisplit`` parser with every subcommand."""
    parser = Parser(prog="trisplit", description="Fractal crushing of granular materials "
                    "(the GRANALOGY model, 1996).")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=Parser)
    for module in SUBCOMMANDS:
        module.add_parser(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
        return args.func(args)
    except TrisplitError as exc:
        # one line, whatever a user's key or value held
        text = str(exc).replace("\r", "\\r").replace("\n", "\\n")
        print(f"trisplit: error: {text}", file=sys.stderr)
        return 2
    except SystemExit as exc:  # --help prints and asks argparse to exit
        return exc.code if isinstance(exc.code, int) else 0
    except OSError as exc:  # a path the checks above could not foresee (disk full, ...)
        where = f" {str(exc.filename)!r}" if exc.filename else ""
        print(f"trisplit: error: file{where}: expected a readable and writable path, "
              f"got {exc.strerror or exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("trisplit: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
