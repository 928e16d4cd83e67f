"""The ``usv-envs`` command: one entry point over usv_envs, baselines and training.

Subcommands import their modules lazily so that ``usv-envs reproduce`` needs no torch.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence


class _Parser(argparse.ArgumentParser):
    """argparse with exit code 2 and no traceback on bad input (argparse's own convention)."""


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="usv-envs", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    from baselines import reproduce

    p = sub.add_parser(
        "reproduce", help="paper scenario with the reference controller: metrics + figures"
    )
    reproduce.add_arguments(p)
    p.set_defaults(handler=reproduce.main)

    from training import train

    p = sub.add_parser("train", help="train an SB3 agent (shared policy over vessels)")
    train.add_arguments(p)
    p.set_defaults(handler=train.main)

    from training import evaluate

    p = sub.add_parser("evaluate", help="score a policy (reference, learned, ...) on scenarios")
    evaluate.add_arguments(p)
    p.set_defaults(handler=evaluate.main)

    from training import bench

    p = sub.add_parser("bench", help="env throughput, with MPE2 / Pendulum ratios and PPO share")
    bench.add_arguments(p)
    p.set_defaults(handler=bench.main)

    from baselines import soak

    p = sub.add_parser("soak", help="random actions on rough seas: no NaN/inf, every end explained")
    soak.add_arguments(p)
    p.set_defaults(handler=soak.main)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    sub_parser = parser._subparsers._group_actions[0].choices[args.command]  # for parser.error
    try:
        return int(args.handler(args, sub_parser) or 0)
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    except ValueError as exc:
        print(f"usv-envs {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
