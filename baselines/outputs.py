"""The output folder of a ``usv-envs`` subcommand."""

from __future__ import annotations

import sys
from pathlib import Path


def made_out_dir(command: str, out: Path) -> bool:
    """Create ``out`` (and its parents); False, having said why on stderr, if it cannot be."""
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        print(f"usv-envs {command}: cannot create --out {out}: {exc}", file=sys.stderr)
        return False
    return True
