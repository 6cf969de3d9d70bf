"""Arrays of named signals (:class:`NamedSignals`, :func:`select_columns`), shared by the simulators.

The linear simulator (:mod:`helirobust.robust.lsim`), the nonlinear one and the campaigns select the channels
of their histories by name through these; :func:`named` and :func:`readonly` make the arrays their frozen
results hold.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from helirobust.errors import InputError

__all__ = ["SignalNameError", "NamedSignals", "named", "select_columns", "readonly"]


class SignalNameError(InputError, KeyError):
    """A signal name that is not among the available ones (a :class:`KeyError` and an :class:`InputError`)."""

    def __str__(self) -> str:  # KeyError would print the message with quotes around it
        return str(self.args[0]) if self.args else ""


def index_of(names: Sequence[str], wanted: Sequence[str] | str, field_name: str) -> list[int]:
    if isinstance(wanted, str):
        wanted = [wanted]
    lookup = {n: i for i, n in enumerate(names)}
    out = []
    for w in wanted:
        if w not in lookup:
            avail = ", ".join(names) if names else "(none)"
            raise SignalNameError(field_name, f"no signal named {w!r}; available: {avail}")
        out.append(lookup[w])
    return out


def select_columns(names: Sequence[str], values: np.ndarray, subset: Sequence[str] | str) -> np.ndarray:
    """Columns of ``values`` (last axis ordered as ``names``) for the signals in ``subset``, in that order.

    Parameters
    ----------
    names : sequence of str
        Names of the last axis of ``values``.
    values : ndarray, shape (..., len(names))
    subset : str or sequence of str
        Signal names to pick. A single name returns ``values[..., i]`` (one axis fewer).

    Raises
    ------
    SignalNameError
        If a name is not in ``names``.
    """
    values = np.asarray(values)
    if values.shape[-1] != len(names):
        raise InputError("values", f"last axis has {values.shape[-1]} columns but {len(names)} names were given")
    idx = index_of(names, subset, "subset")
    if isinstance(subset, str):
        return values[..., idx[0]]
    return values[..., idx]


@dataclass(frozen=True)
class NamedSignals:
    """An array whose last axis is a list of named signals.

    ``values`` has shape ``(..., len(names))``: ``(nt, k)`` for one run, ``(N, nt, k)`` for a batch.
    ``signals["theta"]`` returns the column of that signal; :meth:`select` keeps a subset by name.
    """

    names: tuple[str, ...]
    values: np.ndarray

    def __post_init__(self):
        names = tuple(str(n) for n in self.names)
        object.__setattr__(self, "names", names)
        if len(set(names)) != len(names):
            dup = sorted({n for n in names if names.count(n) > 1})
            raise InputError("names", f"signal names must be unique, repeated: {dup}")
        if self.values.ndim < 1 or self.values.shape[-1] != len(names):
            raise InputError("values", f"last axis must have {len(names)} columns (one per name), "
                                       f"got shape {self.values.shape}")

    def __len__(self) -> int:
        return len(self.names)

    def __iter__(self):
        return iter(self.names)

    def __contains__(self, name: object) -> bool:
        return name in self.names

    def index(self, name: str) -> int:
        """Column of ``name``; raises :class:`SignalNameError` for an unknown name."""
        return index_of(self.names, name, "name")[0]

    def __getitem__(self, name: str) -> np.ndarray:
        return self.values[..., self.index(name)]

    def select(self, names: Sequence[str]) -> "NamedSignals":
        """The signals ``names``, in that order."""
        idx = index_of(self.names, list(names), "names")
        return NamedSignals(tuple(self.names[i] for i in idx), self.values[..., idx])

    def as_dict(self) -> dict[str, np.ndarray]:
        """``{name: column}`` in column order."""
        return {n: self.values[..., i] for i, n in enumerate(self.names)}


def readonly(a, *, copy: bool = False, dtype=None) -> np.ndarray:
    """A read-only array of ``a``, for the fields of frozen results.

    Parameters
    ----------
    a : array_like
    copy : bool
        ``False``: a read-only view of ``numpy.asarray(a, dtype)`` (no copy when ``a`` is already such an array;
        the caller's array keeps its own flags). ``True``: a read-only copy, which later writes to ``a`` cannot
        reach.
    dtype : numpy dtype, optional
    """
    arr = np.array(a, dtype=dtype, copy=True) if copy else np.asarray(a, dtype=dtype).view()
    arr.setflags(write=False)
    return arr


def named(names: Sequence[str], values, *, copy: bool = False) -> NamedSignals:
    """:class:`NamedSignals` of ``values`` with a read-only array, the one way the simulators' results are built.

    Parameters
    ----------
    names : sequence of str
        Signal names, in the order of the last axis of ``values``.
    values : array_like, shape (..., len(names))
        A 1-D ``values`` is one signal's history (a column) when there is one name, otherwise rows of
        ``len(names)`` values.
    copy : bool
        ``True``: the result holds a read-only copy that later writes to ``values`` cannot reach; ``False``: a
        read-only view (for arrays made for the result alone).
    """
    values = np.asarray(values)
    if values.ndim == 1:
        values = values[:, None] if len(names) == 1 else values.reshape(-1, len(names))
    return NamedSignals(tuple(names), readonly(values, copy=copy))
