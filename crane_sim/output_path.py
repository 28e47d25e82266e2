"""Where a command or node writes, checked before anything runs.

Every command that writes (simulate, paper, run, bag export and recover, plot, metrics --json,
animate, sweep) and the recorder node check their output here first, so that a path that
cannot be written (under /proc, a file where a folder is wanted, no permission, a read-only
file system) is one line that says why, not a traceback halfway through a run. The check
writes nothing that stays: it creates and removes a probe file in the nearest folder that
exists.
"""
from __future__ import annotations

import errno
import os
import tempfile
from pathlib import Path

from crane_sim.errors import OutputError


def _why(err: OSError) -> str:
    said = err.strerror or type(err).__name__
    # /proc and the like: the folder exists, but no file can be made in it.
    return f'{said} (no new file can be made there)' if err.errno == errno.ENOENT else said


def check_output(path: str | Path, option: str, *, folder: bool,
                 must_not_exist: bool = False) -> Path:
    """Check that path can be written, as a folder (created with its parents) or as a file.

    Args:
        path: where the command will write.
        option: how the user gave it (`--output`, `--csv`, `output`), for the message.
        folder: True for a folder (an existing one is written into), False for a file.
        must_not_exist: refuse a path that exists already.
    Returns:
        path, as a Path.
    Raises:
        OutputError: one line naming the option, the path and why it cannot be written.
    """
    out = Path(path)
    said = f'{option} = {str(out)!r}'
    if not str(path):
        raise OutputError(f'{said}: empty; allowed: a path to write to')
    if must_not_exist and (out.exists() or out.is_symlink()):
        raise OutputError(f'{said}: exists already; allowed: a path that does not exist yet')
    if out.exists():
        if folder and not out.is_dir():
            raise OutputError(f'{said}: cannot write there: it is a file, and a folder is wanted')
        if not folder and out.is_dir():
            raise OutputError(f'{said}: cannot write there: it is a folder, and a file is '
                              'wanted')
    # The nearest part of the path that exists: every part below it will be created.
    base = out if folder else out.parent
    base = Path(os.path.abspath(base))
    existing = base
    while not existing.exists():
        if existing.is_symlink():
            raise OutputError(f'{said}: cannot write there: {existing} is a broken link')
        existing = existing.parent
    if not existing.is_dir():
        raise OutputError(f'{said}: cannot write there: {existing} is a file, and a folder is '
                          'wanted')
    try:
        with tempfile.NamedTemporaryFile(dir=existing, prefix='.crane_sim_', suffix='.probe'):
            pass
    except OSError as err:
        raise OutputError(f'{said}: cannot write in {existing}: {_why(err)}') from err
    if not folder and out.exists() and not os.access(out, os.W_OK):
        raise OutputError(f'{said}: cannot write there: the file is not writable')
    return out
