"""Named layouts of flat vectors: fields with widths, offsets derived.

The compiled kernels read flat float vectors (the parameter vector, a model's state, the
auxiliary outputs of the right-hand side, a row of outputs). Each is described once here or in
its model's module as a ``Layout``; the integer offsets the kernels use are derived from it (as
module-level constants, which numba compiles in).
"""
from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Field:
    """One named field of a layout: width (entries) and what it holds, with units."""

    name: str
    width: int
    doc: str = ''


class Layout:
    """Fields in order; offsets follow from the widths.

    Args:
        fields: (name, width) or (name, width, doc) tuples, or Fields.
    Raises:
        ValueError: a repeated name or a width below 1.
    """

    def __init__(self, *fields: Field | tuple) -> None:
        self.fields = tuple(f if isinstance(f, Field) else Field(*f) for f in fields)
        self._offset: dict[str, int] = {}
        at = 0
        for f in self.fields:
            if f.name in self._offset or f.width < 1:
                raise ValueError(f'layout field {f.name!r}: repeated or width {f.width} < 1')
            self._offset[f.name] = at
            at += f.width
        self.size = at

    def __add__(self, other: Layout) -> Layout:
        return Layout(*self.fields, *other.fields)

    def __contains__(self, name: str) -> bool:
        return name in self._offset

    def offset(self, name: str) -> int:
        """Index of the first entry of a field."""
        return self._offset[name]

    def width(self, name: str) -> int:
        """Number of entries of a field."""
        return next(f.width for f in self.fields if f.name == name)

    def slice(self, name: str) -> slice:
        """The entries of a field."""
        at = self._offset[name]
        return slice(at, at + self.width(name))

    def names(self) -> tuple[str, ...]:
        """Entry names: the field name for width 1, else name_0, name_1, ... (or x, y, z)."""
        out: list[str] = []
        for f in self.fields:
            if f.width == 1:
                out.append(f.name)
            elif f.width == 3:
                out += [f'{f.name}_{c}' for c in 'xyz']
            else:
                out += [f'{f.name}_{i}' for i in range(f.width)]
        return tuple(out)
