"""``trisplit compare [SCENE] [--grains N] [--seeds N] [--rules a,b] [--p RULE=P]``."""

from __future__ import annotations

from trisplit.cli._common import ArgumentError, as_flags

__all__ = ["add_parser", "FLAGS"]

# compare_rules()'s argument names -> this command's flags
FLAGS = {"grains": "--grains", "seeds": "--seeds", "rules": "--rules", "params": "--p"}


def _params(items: list[str]) -> dict:
    """``["epstein=0.3", ...]`` -> ``{"epstein": {"p": 0.3}}``."""
    params = {}
    for item in items:
        name, _, value = item.partition("=")
        try:
            params[name] = {"p": float(value)}
        except ValueError:
            raise ArgumentError(f"--p {item}: expected RULE=NUMBER, got {value!r}") from None
    return params


def _cmd_compare(args) -> int:
    from trisplit.model.scene import load_scene
    from trisplit.studies.compare import compare_rules, table, write_comparison

    scene = load_scene(args.scene, args.set)
    if scene.specimen.dim != 2:  # its D fits and figure use the 2D sizes 2**(-k/2)
        raise ArgumentError("specimen.dim: expected 2 for trisplit compare (its fits use 2D "
                            "sizes), got 3; scripts/rules_3d.py compares the rules in 3D")
    if args.seeds < 1:
        raise ArgumentError(f"--seeds: expected an integer >= 1, got {args.seeds}")
    rules = args.rules.split(",") if args.rules else None
    with as_flags(**FLAGS):
        runs = compare_rules(scene, args.grains, tuple(range(1, args.seeds + 1)), rules,
                             _params(args.p))
    paths = write_comparison(runs, args.out)
    if not args.quiet:
        print(table(runs), end="")
        print(f"-> {paths['figure']}, {paths['table']}, {paths['json']}")
    return 0


def add_parser(sub) -> None:
    """Add ``compare`` to an argparse subparsers object."""
    p = sub.add_parser("compare", help="every breakage rule on one specimen: figure and table")
    p.add_argument("scene", nargs="?", default=None,
                   help="base scene TOML file (default: the paper's Fig. 5 scene)")
    p.add_argument("--out", default="trisplit-compare", help="output directory")
    p.add_argument("--grains", type=int, default=20000, help="matched grain count, >= 100")
    p.add_argument("--seeds", type=int, default=3, help="seeds per rule (1..N)")
    p.add_argument("--rules", default=None, help="comma-separated rule names (default: all)")
    p.add_argument("--p", action="append", default=[], metavar="RULE=P",
                   help="[breakage] p for one rule (repeatable; default: the rule's own)")
    p.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE",
                   help="override a key of the base scene, e.g. material.a=4 "
                        "(repeatable; default: none)")
    p.add_argument("--quiet", action="store_true", help="do not print the table")
    p.set_defaults(func=_cmd_compare)
