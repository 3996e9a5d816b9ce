"""The cost-bound stop (``problem.cost_bound_stop``): stop a rollout once its J surely exceeds
the solver's bound.

Why it is sound: every term of J (:mod:`.costs`) is a weight K >= 0 times a sum over the rollout's
samples of non-negative values: f1 squared head errors, f2 squared foot pitches, f3 squared
torso velocities, f5 squared torque excesses, f6 hand contact forces (a touch sensor's normal
force, >= 0); f4, the squared weights, is known before any step. So J computed on the first
``k`` steps of a rollout (the samples taken so far, f4 whole) can only grow with ``k`` and is a
lower bound of the final J. That holds for every row of the batch, a row already dropped by the
fall test too (its remaining samples repeat its last ones, and its penalty is >= 0). Robust
design scores a candidate by the mean (or the max) of its replays' J: the mean (max) of their
lower bounds bounds it. No term is excluded: none can decrease in time.

A solver that gives a bound per candidate (the GA: its worst survivor's cost, see
:mod:`talos_sts.optimize.ga`) lets the problem drop every replay of a candidate at the end of the
chunk where that candidate's lower bound passes its bound (:class:`CostBound`, the chunk loop's
``check``, :mod:`talos_sts.robot.early_stop`). Such a candidate's J is then the usual J on its
held series (each replay's remaining samples repeat its last ones; no fall penalty), which is
at least its lower bound and so above its bound: finite and the same for the same point and
bound. The terms and the stand margin of a dropped candidate describe its held series.

Rounding: J is summed in another order than the bound (pairwise sums over the full series), so
a bound could exceed the final J by a few ulps; a candidate stops only when its bound exceeds
the solver's by the relative margin :data:`REL_MARGIN` (1e-9, orders of magnitude above that
rounding, far below any difference that matters).

Stand-up constraint (``require_stand``): this module does not look at the margin. The GA gives
no bound while any member of its population is infeasible, and with a feasible population a
candidate above the worst member's cost ranks behind all of them whatever its margin.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from talos_sts.robot.early_stop import Series

#: A candidate stops only when its lower bound exceeds the solver's bound by this (relative).
REL_MARGIN = 1e-9


class CostBound:
    """The chunk loop's ``check`` that drops candidates whose J surely exceeds their bound.

    Args:
        partial_cost: ``partial_cost(series, rows)``, J of the batch's rows ``rows`` (a slice;
            B,) from their series of the first steps (the problem's own cost on a
            :class:`~talos_sts.robot.early_stop.Series`; a lower bound of the final J).
        bound: the solver's bound per candidate (n,); ``+inf``: none.
        replays: rows per candidate (N = n * replays, candidate-major).
        aggregate: ``"mean"`` or ``"max"``: how a candidate's replays make its J.

    After the rollout ``stopped`` (N,) marks the rows this check dropped and ``stopped_at``
    (N,) the step after which each was dropped (-1 where none).
    """

    def __init__(
        self,
        partial_cost: Callable[[Series, slice], NDArray[np.float64]],
        bound: NDArray[np.float64],
        replays: int,
        aggregate: str,
    ) -> None:
        self.partial_cost = partial_cost
        self.bound = np.asarray(bound, dtype=np.float64).reshape(-1)
        self.replays = int(replays)
        self.aggregate = aggregate
        self.stopped_at = np.full(self.bound.size * self.replays, -1, dtype=np.int64)

    @property
    def stopped(self) -> NDArray[np.bool_]:
        """The rows (N,) this check dropped (a drop is after a chunk, so at a step >= 1)."""
        return np.asarray(self.stopped_at >= 0)

    def lower_bound(self, series: Series, rows: slice = slice(None)) -> NDArray[np.float64]:
        """Lower bound of the J of the candidates of rows ``rows`` (whole candidates; default:
        all) from their series so far (NaN: unknown, e.g. a replay whose state went non-finite)."""
        costs = np.asarray(self.partial_cost(series, rows), dtype=np.float64)
        per = costs.reshape(-1, self.replays)
        return np.asarray(per.max(axis=1) if self.aggregate == "max" else per.mean(axis=1))

    def __call__(
        self, series: Series, live: NDArray[np.bool_], rows: slice = slice(None)
    ) -> NDArray[np.bool_]:
        """Of the batch's rows ``rows`` (whole candidates; default: all), the live ones (B,) to
        drop: all replays of a candidate whose bound is passed."""
        a, b, _ = rows.indices(self.stopped_at.size)
        if a % self.replays or b % self.replays:
            raise ValueError(f"rows {a}:{b} split a candidate's {self.replays} replays")
        bound = self.bound[a // self.replays : b // self.replays]
        finite = np.isfinite(bound)
        if not (finite & live.reshape(-1, self.replays).any(axis=1)).any():
            return np.zeros_like(live)
        lower = self.lower_bound(series, rows)
        with np.errstate(invalid="ignore"):  # NaN compares False: never stopped on it
            over = lower * (1.0 - REL_MARGIN) > bound
        drop = np.repeat(over, self.replays) & live
        self.stopped_at[a:b][drop] = series.steps
        return drop
