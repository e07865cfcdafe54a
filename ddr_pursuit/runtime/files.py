"""Output files written atomically: a temporary file in the same directory, then a rename.

A full disk, a crash or a signal mid-write leaves either the old file or
none, never a truncated one; the temporary file is removed on failure. No
directory is created: the caller names an existing one.
"""
from __future__ import annotations

import contextlib
import os
import tempfile

__all__ = ["atomic_path", "save_png"]


@contextlib.contextmanager
def atomic_path(path: str):
    """Yield a temporary path next to ``path`` [same suffix]; renamed onto ``path`` when the block succeeds.

    Raises the writer's OSError (e.g. ENOSPC) after removing the temporary file.
    """
    d = os.path.dirname(os.path.abspath(path))
    root, ext = os.path.splitext(os.path.basename(path))
    fd, tmp = tempfile.mkstemp(prefix=f".{root}.", suffix=f"{ext}.part" if not ext else ext, dir=d)
    os.close(fd)
    mask = os.umask(0)
    os.umask(mask)
    os.chmod(tmp, 0o666 & ~mask)  # as open() would create it (mkstemp makes it 0600)
    try:
        yield tmp
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def save_png(fig, path: str, dpi: int = 100) -> None:
    """Write the matplotlib figure ``fig`` to ``path`` as PNG at ``dpi`` [dots/inch], atomically, and close it
    (also when the write fails: a figure left open keeps its memory for the rest of the process)."""
    import matplotlib.pyplot as plt
    try:
        with atomic_path(path) as tmp:
            fig.savefig(tmp, dpi=dpi, format="png")
    finally:
        plt.close(fig)
