"""A run directory's files: written atomically, never overwritten by another run.

Every file of a run (model, normalisation statistics, config, log, checkpoints, best model) is
written to a temporary file beside it and renamed into place, so a reader sees the old file or
the new one, never a part. While a run saves, SIGINT and SIGTERM are held until the save is
done, so a second Ctrl-C cannot cut it short either.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import signal
import socket
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path as FsPath
from typing import Any

from training.configs_io import ConfigFileError, _yaml

RUN_MARKERS = ("config.yaml", "model.zip", "command.txt", "train_log.yaml")


def write_atomically(path: FsPath, write: Callable[[FsPath], Any], suffix: str = "") -> None:
    """Call ``write(tmp)`` on a temporary file in ``path``'s directory, then rename it onto
    ``path``. ``suffix`` keeps the extension a writer insists on (SB3 appends ``.zip``)."""
    path = FsPath(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=f".tmp{suffix}", dir=path.parent)
    os.close(fd)
    try:
        write(FsPath(tmp))
        os.replace(tmp, path)
    finally:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)


def write_text_atomically(path: FsPath, text: str) -> None:
    write_atomically(path, lambda tmp: tmp.write_text(text))


@contextlib.contextmanager
def signals_held() -> Iterator[list[int]]:
    """SIGINT and SIGTERM are recorded, not acted on, inside the block (main thread only);
    the list yielded holds what arrived."""
    arrived: list[int] = []
    if not _in_main_thread():
        yield arrived
        return
    previous = {sig: signal.getsignal(sig) for sig in (signal.SIGINT, signal.SIGTERM)}
    for sig in previous:
        signal.signal(sig, lambda signum, frame: arrived.append(signum))
    try:
        yield arrived
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


@contextlib.contextmanager
def saving() -> Iterator[None]:
    """A save that SIGINT and SIGTERM cannot cut short: a signal that arrives inside the block
    interrupts (KeyboardInterrupt) after it, once the files are whole."""
    with signals_held() as arrived:
        yield
    if arrived:
        raise KeyboardInterrupt


class StopRequest:
    """Set by :func:`interruptible` when SIGINT or SIGTERM arrives; a training loop checks
    it between steps."""

    def __init__(self) -> None:
        self.requested = False


@contextlib.contextmanager
def interruptible() -> Iterator[StopRequest]:
    """Inside the block SIGINT and SIGTERM stop the run as Ctrl-C does: the first raises
    KeyboardInterrupt (the caller then saves and exits) and sets the request yielded.

    The request is what a training loop checks between steps: Python drops a
    KeyboardInterrupt raised inside an object's finaliser ("Exception ignored in ..."), and
    while numba compiles, finalisers run all the time. Later signals only set the request,
    so that none cuts the first one's unwinding short (the saves hold them:
    :func:`signals_held`)."""
    request = StopRequest()
    if not _in_main_thread():
        yield request
        return
    previous = {sig: signal.getsignal(sig) for sig in (signal.SIGINT, signal.SIGTERM)}

    def interrupt(signum, frame):
        first = not request.requested
        request.requested = True
        if first:
            raise KeyboardInterrupt

    for sig in previous:
        signal.signal(sig, interrupt)
    try:
        yield request
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def _in_main_thread() -> bool:
    import threading

    return threading.current_thread() is threading.main_thread()


CLAIM = ".claim"  # "pid host" of the process that writes a run directory
TRAINED = ("model.zip", "checkpoints", "checkpoint", "train_log.yaml")  # a run has trained


def _claim(out: FsPath) -> FsPath:
    """Create ``out/.claim`` for this process, atomically; refuse (ConfigFileError) while
    another live process holds it. A claim whose process is gone (on this host) is taken."""
    claim = out / CLAIM
    me = f"{os.getpid()} {socket.gethostname()}"
    for _ in range(2):
        try:
            fd = os.open(claim, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
        except FileExistsError:
            holder = _holder(claim)
            if holder is not None:
                raise ConfigFileError(
                    f"--out {out} is being written by another run ({holder}): wait for it "
                    "to end, or pass another --out"
                ) from None
            claim.unlink(missing_ok=True)  # its process is gone: a stale claim
            continue
        with os.fdopen(fd, "w") as f:
            f.write(me + "\n")
        return claim
    raise ConfigFileError(f"--out {out}: cannot claim it (another run claims it at once)")


def _holder(claim: FsPath) -> str | None:
    """Who holds ``claim`` ("pid N on host"), or None if its process has ended."""
    try:
        pid_text, host = [*claim.read_text().split(), "", ""][:2]
        pid = int(pid_text)
    except (OSError, ValueError):
        return "an unreadable claim"  # being written, or damaged: leave it
    if host != socket.gethostname():
        return f"pid {pid} on {host}"
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return None
    except PermissionError:
        pass  # alive, another user's
    return f"pid {pid}"


@contextlib.contextmanager
def run_dir(out: FsPath, overwrite: bool = False, resume: bool = False) -> Iterator[FsPath]:
    """``out``, claimed for this process while the body runs (two processes never write
    one run: the second is refused in one line) and released at the end.

    A new run (``resume`` False) needs ``out`` to be missing or empty, or ``overwrite`` and a
    run there, which is then replaced. If the body fails before the run trained (no model,
    checkpoint or training log), what it wrote is removed again, so that a retry of the same
    command is accepted."""
    if out.exists() and not out.is_dir():
        raise ConfigFileError(f"--out {out} is a file, not a directory")
    if (out / CLAIM).exists() and (holder := _holder(out / CLAIM)) is not None:
        raise ConfigFileError(f"--out {out} is being written by another run ({holder})")
    existed = out.is_dir()
    if not resume and existed and any(p.name != CLAIM for p in out.iterdir()):
        if not overwrite:
            raise ConfigFileError(
                f"--out {out} is not empty (a run is never overwritten: pass --overwrite to "
                f"replace it, --resume {out} to continue it, or another --out)"
            )
        if not any((out / name).exists() for name in RUN_MARKERS):
            raise ConfigFileError(f"--out {out} holds files but no run: not replacing it")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigFileError(f"--out {out}: {exc.strerror or exc}") from None
    claim = _claim(out)
    try:
        if not resume:
            _empty(out, keep=claim)
        yield out
    except BaseException:
        if not resume and not any((out / name).exists() for name in TRAINED):
            _empty(out, keep=claim)  # nothing trained: leave nothing behind
            if not existed:
                claim.unlink(missing_ok=True)
                out.rmdir()
        raise
    finally:
        claim.unlink(missing_ok=True)


def _empty(out: FsPath, keep: FsPath) -> None:
    for path in out.iterdir():
        if path != keep:
            shutil.rmtree(path) if path.is_dir() and not path.is_symlink() else path.unlink()


def save_yaml(path: FsPath, data: dict[str, Any], append: bool = False) -> None:
    """Write ``data`` (``append``: as one more entry of a YAML list), atomically."""
    yaml = _yaml()
    text = yaml.safe_dump([data] if append else data, sort_keys=False)
    path = FsPath(path)
    if append and path.is_file():
        text = path.read_text() + text
    write_text_atomically(path, text)
