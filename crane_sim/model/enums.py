"""Model choices and integration status as IntEnums (usable inside numba-compiled code).

Every model choice of the schema (a 'str' parameter with choices) is resolved once, by the
parameter dataclasses' from_parameters, into its member here; nothing compares a choice as a
string after that. The parameter vector stores a choice as a float; kernels compare
``int(p[...])`` with the members. A member prints as the schema's spelling.
"""
from __future__ import annotations

from enum import IntEnum
from typing import Self


class Choice(IntEnum):
    """An IntEnum whose members are named by the schema's strings, lower case."""

    @classmethod
    def from_text(cls, text: str) -> Self:
        """The member named by a schema value such as 'rigid_body'.

        Raises:
            ValueError: no member of that name.
        """
        try:
            return cls[text.upper()]
        except KeyError:
            raise ValueError(f'{text!r} is no {cls.__name__}; allowed: '
                             + ', '.join(m.text for m in cls)) from None

    @property
    def text(self) -> str:
        """The schema's spelling."""
        return self.name.lower()

    def __str__(self) -> str:
        return self.text

    def __format__(self, spec: str) -> str:
        return format(self.text, spec)


class Body(Choice):
    """load.model: a point mass, or a rigid cuboid with its attitude."""

    PARTICLE = 0
    RIGID_BODY = 1


class Coupling(Choice):
    """load.coupling of a rigid body: full (Newton-Euler) or one_way (the hook as a particle)."""

    FULL = 0
    ONE_WAY = 1


class Suspension(Choice):
    """load.suspension: the rope at the top face's centre, or a hook block on four slings."""

    SINGLE = 0
    FOUR_SLINGS = 1


class HookDepth(Choice):
    """initial_load.hook_depth: how deep the hook starts below the tip."""

    UNSTRETCHED = 0
    STATIC = 1
    GIVEN = 2


class Method(Choice):
    """integrator.method of an offline run: DOP853 (adaptive) or RK4 with substeps."""

    ADAPTIVE = 0
    FIXED_STEP = 1


class InputShaper(Choice):
    """control_profiles shaper: the input shaper convolved with every pulse."""

    NONE = 0
    ZV = 1
    ZVD = 2
    EI = 3
    ZVD2 = 4


class RopeModel(Choice):
    """rope.model: elastic (tension only) or rigid (inextensible constraint)."""

    ELASTIC = 0
    RIGID = 1


class LoadModel(Choice):
    """The load model as the kernels dispatch on it (load.model with load.coupling and
    load.suspension): one member per registered load module (crane_sim.model.loads)."""

    PARTICLE = 0
    FULL = 1
    ONE_WAY = 2
    FOUR_SLINGS = 3


class Orientation(Choice):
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


def typed_fields(record: object) -> None:
    """Make a frozen parameter record's choice fields members of their enum, at construction
    (its __post_init__): a field annotated with a Choice takes its member, the member's text
    ('full') or its value, converted; a field annotated with another record class must hold
    one. So dataclasses.replace(load, coupling='full') gives Coupling.FULL, never the text.

    Raises:
        ParameterError: a value that is no member's text or value, or a record of another
            kind, naming the record's field, the value and what is allowed.
    """
    from crane_sim.errors import ParameterError
    owner = type(record)
    for name, kind in _choice_fields(owner):
        value = getattr(record, name)
        if isinstance(value, kind):
            continue
        where = f'{owner.__name__}.{name} = {value!r}'
        if not isinstance(kind, type) or not issubclass(kind, Choice):
            raise ParameterError(f'{where}: not a {kind.__name__}; allowed: a {kind.__name__}')
        allowed = ', '.join(repr(m.text) for m in kind)
        try:
            if isinstance(value, str):
                member = kind.from_text(value)
            elif isinstance(value, int) and not isinstance(value, bool):
                member = kind(value)
            else:
                raise ValueError(value)
        except ValueError:
            raise ParameterError(f'{where}: no {kind.__name__}; allowed: {kind.__name__} '
                                 f'members or their text, one of {allowed}') from None
        object.__setattr__(record, name, member)


_FIELDS: dict[type, tuple[tuple[str, type], ...]] = {}


def _choice_fields(owner: type) -> tuple[tuple[str, type], ...]:
    """The fields of a dataclass annotated with a Choice or with another dataclass (cached)."""
    found = _FIELDS.get(owner)
    if found is None:
        import dataclasses
        import typing
        hints = typing.get_type_hints(owner)
        found = tuple((f.name, hints[f.name]) for f in dataclasses.fields(owner)
                      if isinstance(hints.get(f.name), type) and (
                          issubclass(hints[f.name], Choice)
                          or dataclasses.is_dataclass(hints[f.name])))
        _FIELDS[owner] = found
    return found
