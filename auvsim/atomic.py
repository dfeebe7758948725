"""Atomic file writes: a temporary file in the same folder, fsync, then `os.replace`."""

from __future__ import annotations

import functools
import os
import tempfile
from pathlib import Path


@functools.cache
def _umask() -> int:
    """The process umask, read without changing it where the OS allows (os.umask sets it to read it)."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("Umask:"):
                return int(line.split()[1], 8)
    except (OSError, ValueError):
        pass
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def atomic_write_bytes(path: str | Path, data: bytes, *, prefix: str | None = None, suffix: str = ".tmp") -> Path:
    """Write `data` so that readers see the old file or the whole new one, never half of it.

    The temporary file is `<prefix><name>.<random><suffix>` beside `path` (default prefix `.`), removed
    if the write fails, so an interrupted run leaves at most a hidden temp file that cleanup can match.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(
        prefix=f"{'.' if prefix is None else prefix}{path.name}.", suffix=suffix, dir=path.parent
    )
    try:
        # mkstemp creates 0600; the result should carry the mode a plain open() would give it.
        os.fchmod(fd, 0o666 & ~_umask())
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except OSError as exc:
        Path(tmp).unlink(missing_ok=True)
        if exc.filename is None:  # a failed write() names no file: name the one the user would look for
            raise OSError(exc.errno, exc.strerror, str(path)) from exc
        raise
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def atomic_write_text(path: str | Path, text: str, *, prefix: str | None = None) -> Path:
    """`atomic_write_bytes` for UTF-8 text."""
    return atomic_write_bytes(path, text.encode(), prefix=prefix)
