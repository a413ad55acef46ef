"""Named fields of the flat vectors handed to generated code (as do-mpc's ``model.x['name']``).

The generated functions take plain vectors (``opts``, ``eopts``, ``senv``): C and CasADi want one
array per input.  A :class:`Layout` declares the fields of one such vector once, in order; code reads
a vector through :meth:`Layout.view` by field name (``eo.h``, ``s.gm_sigma``) and builds one with
:meth:`Layout.pack`, so no offset is typed anywhere else.  The C drivers get the offsets from the
same layout (written into their preamble).
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from .errors import InputError


class Layout:
    """The fields of a flat vector: names and lengths, in order.

    Parameters
    ----------
    name : str
        The vector's name (for messages).
    fields : iterable
        Field names (length 1) or ``(name, length)`` pairs, in vector order.
    """

    def __init__(self, name: str, fields):
        self.name = name
        self.fields = tuple((f, 1) if isinstance(f, str) else (str(f[0]), int(f[1])) for f in fields)
        self.offset: dict[str, int] = {}
        o = 0
        for f, n in self.fields:
            self.offset[f] = o
            o += n
        self.size = o
        self.length = dict(self.fields)

    @property
    def names(self) -> tuple:
        """Field names, in order."""
        return tuple(f for f, _ in self.fields)

    def view(self, vec) -> Fields:
        """``vec`` (a NumPy array, list or CasADi vector of :attr:`size`) read by field name."""
        return Fields(self, vec)

    def pack(self, values: Mapping) -> np.ndarray:
        """The vector of ``values`` (every field, by name: a number, or a sequence of the field's length)."""
        missing = [f for f in self.names if f not in values]
        if missing:
            raise InputError(f"{self.name}: no value for {', '.join(missing)}")
        out = np.zeros(self.size)
        for f, n in self.fields:
            v = values[f]
            if n == 1 and isinstance(v, (int, float)):    # a number: no array made (a batch packs per run)
                out[self.offset[f]] = v
                continue
            v = np.ravel(np.asarray(v, dtype=float))
            if v.size != n:
                raise InputError(f"{self.name}.{f} needs {n} value(s), got {v.size}")
            out[self.offset[f]:self.offset[f] + n] = v
        return out


class Fields:
    """A vector seen through its :class:`Layout`: ``fields.name`` or ``fields["name"]`` is its entry
    (length 1) or its slice."""

    __slots__ = ("_layout", "_vec")

    def __init__(self, layout: Layout, vec):
        self._layout = layout
        self._vec = vec

    def __getitem__(self, name: str):
        layout = self._layout
        if name not in layout.offset:
            raise KeyError(f"{layout.name} has no field {name!r}; it has {', '.join(layout.names)}")
        o, n = layout.offset[name], layout.length[name]
        return self._vec[o] if n == 1 else self._vec[o:o + n]

    def __getattr__(self, name: str):
        try:
            return self[name]
        except KeyError as err:
            raise AttributeError(str(err)) from None
