"""Model choices and integration status as IntEnums (usable inside numba-compiled code).

The parameter vector stores a choice as a float; kernels compare ``int(p[...])`` with the
members. The schema's strings map to members through ``from_text``.
"""
from __future__ import annotations

from enum import IntEnum


class _Choice(IntEnum):
    """An IntEnum whose members are named by the schema's strings, lower case."""

    @classmethod
    def from_text(cls, text: str) -> _Choice:
        """The member named by a schema value such as 'rigid_body'."""
        return cls[text.upper()]

    @property
    def text(self) -> str:
        """The schema's spelling."""
        return self.name.lower()


class RopeModel(_Choice):
    """rope.model: elastic (tension only) or rigid (inextensible constraint)."""

    ELASTIC = 0
    RIGID = 1


class LoadModel(_Choice):
    """The load model as the kernels dispatch on it (load.model with load.coupling and
    load.suspension): one member per registered load module (crane_sim.model.loads)."""

    PARTICLE = 0
    FULL = 1
    ONE_WAY = 2
    FOUR_SLINGS = 3


class Orientation(_Choice):
    """load.orientation: the coordinates integrated for the body's attitude."""

    QUATERNION = 0
    BRYANT = 1

    def width(self) -> int:
        """State entries of the orientation and its rates: (w, x, y, z) + omega, or the three
        Bryant angles + their rates."""
        return 7 if self is Orientation.QUATERNION else 6


class Status(IntEnum):
    """Outcome of an integration."""

    OK = 0
    FAIL_NAN = 1
    FAIL_ROPE_PUSH = 2
    FAIL_BRYANT = 3
    FAIL_STEP_SIZE = 4
    FAIL_MAX_STEPS = 5


STATUS_TEXT: dict[int, str] = {
    Status.OK: 'ok',
    Status.FAIL_NAN: 'the state became NaN or infinite',
    Status.FAIL_ROPE_PUSH: 'the rigid rope would have to push (tension below zero)',
    Status.FAIL_BRYANT: 'the Bryant angles reached their singularity (cos(Theta) near zero)',
    Status.FAIL_STEP_SIZE: 'the adaptive step size fell below its floor',
    Status.FAIL_MAX_STEPS: 'the adaptive integrator took more steps than allowed',
}
