"""Disk write-back behind a growing file, so closing it does not wait for all of it.

A log is fsync'ed once, at close (:meth:`~motionlog.schemas.log.LogWriter.close`). For a
large output written quickly that one call waits for every dirty page: 0.2 s for the
175 MB of a 10-min ``echo`` replay (bench/replay.py), with the writer idle. A
:class:`SyncBehind` calls ``fdatasync`` from its own thread each time another
:data:`SYNC_BEHIND_BYTES` were handed to the OS, so the disk writes while the writer keeps
working (``fdatasync`` releases the GIL) and the final fsync finds a few MiB left. It also
puts a recording on the disk within seconds instead of whenever the kernel chooses. Errors
are left to the writer's own fsync at close, which reports them.
"""

from __future__ import annotations

import os
import threading

SYNC_BEHIND_BYTES = 16 * 1024 * 1024  # write back every this many new bytes
_datasync = getattr(os, "fdatasync", os.fsync)  # macOS has no fdatasync


class SyncBehind:
    """Background ``fdatasync`` of one file descriptor (a duplicate of it, so the writer
    may close its own at any time); :meth:`close` before the writer's final fsync."""

    def __init__(self, fd: int, every: int | None = None) -> None:
        self._fd = fd
        self._every = SYNC_BEHIND_BYTES if every is None else every
        self._asked = 0  # file size the last request covers
        self._cond = threading.Condition()
        self._thread: threading.Thread | None = None
        self._dup = -1
        self._stopping = False
        self.synced = 0  # bytes known to be on the disk

    def written(self, size: int) -> None:
        """The file now holds ``size`` bytes handed to the OS."""
        if size - self._asked < self._every or self._stopping:
            return
        with self._cond:
            self._asked = size
            if self._thread is None:  # first use: a thread only for files that grow
                self._dup = os.dup(self._fd)
                self._thread = threading.Thread(target=self._run, daemon=True,
                                                name="sync-behind")  # fmt: skip
                self._thread.start()
            self._cond.notify()

    def _run(self) -> None:
        done = 0
        while True:
            with self._cond:
                while not self._stopping and self._asked <= done:
                    self._cond.wait()
                if self._stopping:
                    return
                target = self._asked
            try:
                _datasync(self._dup)
            except OSError:
                return
            done = self.synced = target

    def close(self) -> None:
        """Stop the thread (an ``fdatasync`` under way finishes first)."""
        with self._cond:
            self._stopping = True
            self._cond.notify()
        if self._thread is not None:
            self._thread.join()
            os.close(self._dup)
            self._thread = None
