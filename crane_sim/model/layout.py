"""Named layouts of flat vectors: fields with widths (and units, entry names), offsets derived.

The compiled kernels read flat float vectors (the parameter vector, a model's state, the
auxiliary outputs of the right-hand side, a row of outputs). Each is described once here or in
its model's module as a ``Layout``; the integer offsets the kernels use are derived from it (as
module-level constants, which numba compiles in), and the readers of a row take positions from
it by name.
"""
from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Field:
    """One named field of a layout: width (entries), what it holds, the unit of its entries
    (one for all, or one per entry) and, where they are not the default, their names."""

    name: str
    width: int
    doc: str = ''
    unit: str | tuple[str, ...] = ''
    entries: tuple[str, ...] = ()

    def entry_names(self) -> tuple[str, ...]:
        """The entries' names: entries if given, else name for width 1, name_x, name_y,
        name_z for width 3, name_0, name_1, ... otherwise."""
        if self.entries:
            return self.entries
        if self.width == 1:
            return (self.name,)
        if self.width == 3:
            return tuple(f'{self.name}_{c}' for c in 'xyz')
        return tuple(f'{self.name}_{i}' for i in range(self.width))

    def entry_units(self) -> tuple[str, ...]:
        """The unit of each entry."""
        return self.unit if isinstance(self.unit, tuple) else (self.unit,) * self.width


class Layout:
    """Fields in order; offsets follow from the widths.

    Args:
        fields: (name, width) or (name, width, doc) tuples, or Fields.
    Raises:
        ValueError: a repeated name or a width below 1, entry names or units that do not
            match the width.
    """

    def __init__(self, *fields: Field | tuple) -> None:
        self.fields = tuple(f if isinstance(f, Field) else Field(*f) for f in fields)
        self._offset: dict[str, int] = {}
        self._slice: dict[str, slice] = {}
        at = 0
        for f in self.fields:
            if f.name in self._offset or f.width < 1:
                raise ValueError(f'layout field {f.name!r}: repeated or width {f.width} < 1')
            if len(f.entry_names()) != f.width or len(f.entry_units()) != f.width:
                raise ValueError(f'layout field {f.name!r}: {len(f.entry_names())} entry '
                                 f'names, {len(f.entry_units())} units for width {f.width}')
            self._offset[f.name] = at
            self._slice[f.name] = slice(at, at + f.width)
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
        return self._slice[name].stop - self._slice[name].start

    def slice(self, name: str) -> slice:
        """The entries of a field."""
        return self._slice[name]

    def names(self) -> tuple[str, ...]:
        """Every entry's name, in order (Field.entry_names)."""
        return tuple(n for f in self.fields for n in f.entry_names())

    def units(self) -> tuple[str, ...]:
        """Every entry's unit, in order."""
        return tuple(u for f in self.fields for u in f.entry_units())

    def index(self) -> dict[str, int]:
        """The position of every entry by its name."""
        return {name: i for i, name in enumerate(self.names())}
