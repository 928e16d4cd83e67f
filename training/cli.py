"""The ``usv-envs`` command: one entry point over usv_envs, baselines and training.

Subcommands import their modules lazily so that ``usv-envs reproduce`` needs no torch.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

# (name, module with add_arguments/main, help). Each module imports its heavy dependencies
# (torch, SB3) inside its functions, so `usv-envs reproduce` needs neither.
SUBCOMMANDS = (
    ("reproduce", "baselines.reproduce", "paper scenario, reference controller: metrics, figures"),
    ("ladder", "baselines.ladder", "reference controller across sea states, currents, winds"),
    ("train", "training.train", "train an SB3 agent (shared policy over vessels)"),
    ("evaluate", "training.evaluate", "score a policy (reference, learned, ...) on scenarios"),
    ("bench", "training.bench", "env throughput, with MPE2 / Pendulum ratios and PPO share"),
    ("soak", "baselines.soak", "random actions on rough seas: no NaN/inf, every end explained"),
)


class _Parser(argparse.ArgumentParser):
    """argparse with exit code 2, no traceback and one line on bad input (no usage block)."""

    def error(self, message: str):  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="usv-envs", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    for name, module, help_text in SUBCOMMANDS:
        mod = importlib.import_module(module)
        p = sub.add_parser(name, help=help_text)
        mod.add_arguments(p)
        p.set_defaults(handler=mod.main)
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
