"""What the envs accept as actions and seeds, checked before anything changes.

Actions: real numbers only.
numpy would read strings and bytes as numbers (``"0.5"``), drop the imaginary part of a complex
value and the mask of a masked array, and a torch tensor that requires grad cannot become an
array at all. Each of these is refused with a ``ValueError`` that says why.

Seeds: a non-negative integer (a Python or numpy integer, not a bool or a string) or None.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from usv_envs.envs.config import short_repr

REAL_KINDS = "fiub"  # float, signed and unsigned integer, bool


def real_action_array(value: Any, what: str, shape: tuple[int, ...]) -> np.ndarray:
    """``value`` as a new C-ordered float64 array of ``shape``; ``ValueError`` naming
    ``what`` (e.g. "action of usv_1") if it is not real numeric input of that shape."""
    expected = f"numeric with shape {shape}"
    if value is None:  # numpy would read it as a NaN of shape ()
        raise ValueError(f"{what} must be {expected}, got None")
    if isinstance(value, np.ma.MaskedArray):
        raise ValueError(f"{what} must be {expected}, got a masked array (fill it first)")
    if getattr(value, "requires_grad", False):
        raise ValueError(f"{what} is a tensor that requires grad: pass tensor.detach()")
    try:
        raw = np.asarray(value)
    except (TypeError, ValueError, RuntimeError) as exc:
        raise ValueError(f"{what} must be {expected}: {exc}") from None
    if raw.dtype.kind not in REAL_KINDS:
        raise ValueError(f"{what} must be {expected}, got dtype {raw.dtype} (real numbers only)")
    if raw.shape != shape:
        raise ValueError(f"{what} must have shape {shape}, got shape {raw.shape}")
    return np.array(raw, dtype=np.float64, order="C")


def checked_seed(seed: Any) -> int | None:
    """``seed`` as an int (or None); ``ValueError`` for anything Gymnasium's seeding would
    refuse or misread (a string is not a sequence of seeds, a bool is not a seed)."""
    if seed is None:
        return None
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer):
        raise ValueError(f"seed must be a non-negative integer or None, got {short_repr(seed)}")
    if seed < 0:
        raise ValueError(f"seed must be a non-negative integer or None, got {int(seed)}")
    return int(seed)


def checked_seeds(seed: Any, count: int) -> list[int | None]:
    """One seed per sub-env: ``seed + i`` for an integer, the entries of a sequence of
    ``count`` integers, or None for each. Every entry is checked before any is used."""
    if seed is None:
        return [None] * count
    if isinstance(seed, int | np.integer) and not isinstance(seed, bool):
        first = checked_seed(seed)
        return [first + i for i in range(count)]
    if isinstance(seed, str | bytes) or not hasattr(seed, "__len__"):
        raise ValueError(f"seed must be an integer, a sequence of {count} integers or None")
    if len(seed) != count:
        raise ValueError(f"need {count} seeds, got {len(seed)}")
    return [checked_seed(s) for s in seed]
