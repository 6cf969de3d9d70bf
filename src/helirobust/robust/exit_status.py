"""Why a simulation stopped (:class:`ExitStatus`), shared by every simulator.

The linear simulator (:mod:`helirobust.robust.lsim`), the nonlinear one and the campaigns all return an
:class:`ExitStatus` with their histories; its integer code is what batch results store. :class:`RunStatus`
gives a run's result its ``completed`` and ``n_samples``.
"""

from __future__ import annotations

import enum

__all__ = ["ExitStatus", "RunStatus"]


class ExitStatus(enum.Enum):
    """Why a simulation stopped. Shared by the linear and nonlinear simulators.

    The integer :attr:`code` of each member is stable (it is stored in arrays of batch results); new members
    are only ever appended.
    """

    #: The whole requested time grid was simulated.
    COMPLETED = "completed"
    #: The state norm exceeded the divergence bound.
    DIVERGED = "diverged"
    #: The state (or a derivative) became NaN or infinite.
    NONFINITE = "nonfinite"
    #: The trajectory left the domain where the model is valid (e.g. advance ratio or attitude limits).
    LEFT_VALIDITY = "left_validity"
    #: A numerical solver (adaptive integrator, implicit step, trim) failed to converge.
    SOLVER_FAILED = "solver_failed"
    #: A wall-clock or step-count limit was reached before the end of the grid.
    TIME_LIMIT = "time_limit"

    @property
    def ok(self) -> bool:
        """True only for :attr:`COMPLETED`."""
        return self is ExitStatus.COMPLETED

    @property
    def code(self) -> int:
        """Stable small integer for this status (its position in the declaration order)."""
        return _STATUS_ORDER.index(self)

    @classmethod
    def from_code(cls, code: int) -> "ExitStatus":
        """Inverse of :attr:`code`."""
        try:
            return _STATUS_ORDER[int(code)]
        except IndexError:
            raise ValueError(f"no ExitStatus has code {code}; codes are 0..{len(_STATUS_ORDER) - 1}") from None


_STATUS_ORDER: tuple[ExitStatus, ...] = tuple(ExitStatus)


class RunStatus:
    """What every one-run result derives from its ``status`` (an :class:`ExitStatus`) and its time grid ``t``
    (a mixin of the frozen result dataclasses; it adds no field)."""

    __slots__ = ()

    @property
    def completed(self) -> bool:
        """True when the whole requested grid was simulated."""
        return self.status is ExitStatus.COMPLETED

    @property
    def n_samples(self) -> int:
        """Number of samples of the history (the whole grid when completed)."""
        return int(self.t.size)
