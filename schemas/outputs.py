"""Outputs never replace inputs: one check every command runs before it writes anything.

A command's output is refused when it is, or resolves to (symlinks, ``..``, hard links: the
same device and inode), one of its inputs or another of its outputs, and, for commands that
create a session (``record``, ``import``), when it already exists unless ``--overwrite``.
"""

from __future__ import annotations

import os
from collections.abc import Iterable
from pathlib import Path

from .errors import MotionlogError

PathLike = str | os.PathLike


def same_file(a: PathLike, b: PathLike) -> bool:
    """Whether two paths name one file: equal once resolved, or one inode (a hard link)."""
    pa, pb = Path(a), Path(b)
    if pa.resolve() == pb.resolve():
        return True
    try:
        return os.path.samefile(pa, pb)
    except OSError:  # one of them does not exist (yet): not the same file
        return False


def guard_outputs(
    command: str,
    inputs: Iterable[PathLike | None],
    outputs: Iterable[PathLike | None],
    *,
    overwrite: bool = True,
    folders: Iterable[PathLike | None] = (),
) -> None:
    """Refuse, with one line, outputs that would replace an input or each other.

    ``outputs`` are files; ``folders`` are output folders (``export -o DIR``), refused when
    one is an input or an existing file. With ``overwrite=False`` an existing output is
    refused too (``--overwrite`` replaces it).
    """
    ins = [Path(p) for p in inputs if p is not None]
    outs = [Path(p) for p in outputs if p is not None]
    dirs = [Path(p) for p in folders if p is not None]
    for i, out in enumerate(outs):
        for src in ins:
            if same_file(out, src):
                raise MotionlogError(
                    f"{command}: {out} would overwrite the input {src}; write somewhere else"
                )
        for other in outs[:i]:
            if same_file(out, other):
                raise MotionlogError(f"{command}: outputs {other} and {out} are the same file")
        if not overwrite and (out.exists() or out.is_symlink()):
            raise MotionlogError(f"{out}: exists; give --overwrite to replace it")
    for folder in dirs:
        for src in ins:
            if same_file(folder, src):
                raise MotionlogError(f"{command}: {folder} would overwrite the input {src}")
        if folder.exists() and not folder.is_dir():
            raise MotionlogError(f"{command}: output {folder} is a file, not a folder")
