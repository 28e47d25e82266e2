"""Errors of the bag package: all are `crane_sim.errors.BagError`, with a one-line message."""
from __future__ import annotations

from crane_sim.errors import BagError


class BagWriterError(BagError):
    """A bag cannot be created or written: it exists already, it is closed, a bad option."""


class BagReaderError(BagError):
    """A bag cannot be read: missing, truncated, corrupted, or a message type is unknown."""


__all__ = ['BagError', 'BagReaderError', 'BagWriterError']
