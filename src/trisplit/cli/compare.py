"""``trisplit compare [SCENE] [--grains N] [--seeds N] [--rules a,b] [--p RULE=P]``."""

from __future__ import annotations

from trisplit.errors import TrisplitError

__all__ = ["add_parser"]


def _cmd_compare(args) -> int:
    from trisplit.engine.rules import RULES
    from trisplit.model.scene import load_scene
    from trisplit.studies.compare import compare_rules, table, write_comparison

    scene = load_scene(args.scene, args.set)
    if args.grains < 100 or args.seeds < 1:
        raise TrisplitError(f"--grains, --seeds: expected >= 100 and >= 1, got {args.grains}, {args.seeds}")
    rules = args.rules.split(",") if args.rules else None
    unknown = [r for r in rules or [] if r not in RULES]
    if unknown:
        raise TrisplitError(f"--rules: expected names from {list(RULES)}, got {unknown}")
    params = {}
    for item in args.p:
        name, _, value = item.partition("=")
        try:
            params[name] = {"p": float(value)}
        except ValueError:
            raise TrisplitError(f"--p {item}: expected RULE=NUMBER, got {value!r}") from None
        if name not in RULES:
            raise TrisplitError(f"--p {item}: expected a rule from {list(RULES)}, got {name!r}")
    runs = compare_rules(scene, args.grains, tuple(range(1, args.seeds + 1)), rules, params)
    paths = write_comparison(runs, args.out)
    if not args.quiet:
        print(table(runs), end="")
        print(f"-> {paths['figure']}, {paths['table']}, {paths['json']}")
    return 0


def add_parser(sub) -> None:
    """Add ``compare`` to an argparse subparsers object."""
    p = sub.add_parser("compare", help="every breakage rule on one specimen: figure and table")
    p.add_argument("scene", nargs="?", default=None, help="base scene TOML file")
    p.add_argument("--out", default="trisplit-compare", help="output directory")
    p.add_argument("--grains", type=int, default=20000, help="matched grain count")
    p.add_argument("--seeds", type=int, default=3, help="seeds per rule (1..N)")
    p.add_argument("--rules", default=None, help="comma-separated rule names (default all)")
    p.add_argument("--p", action="append", default=[], metavar="RULE=P",
                     help="[breakage] p for one rule (repeatable; default: the rule's own)")
    p.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE")
    p.add_argument("--quiet", action="store_true", help="do not print the table")
    p.set_defaults(func=_cmd_compare)
