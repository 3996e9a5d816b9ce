"""The one result type every solver returns, named after :class:`scipy.optimize.OptimizeResult`."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from talos_sts.io import json_float, to_jsonable

__all__ = ["History", "OptimizeResult"]

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]


def _readonly(a: npt.ArrayLike, dtype: type) -> Any:
    arr: np.ndarray[Any, Any] = np.array(a, dtype=dtype, copy=True)
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, eq=False)
class History:
    """Convergence history: one entry per batch the problem evaluated.

    Attributes:
        nfev: cumulative number of evaluated points after each batch, shape ``(n_batches,)``.
        best_fun: cost of the best point found so far after each batch (the same ranking as the
            result's ``x``: feasible points first), shape ``(n_batches,)``.
        time_s: wall time (s) since the start of the run when each batch finished, shape
            ``(n_batches,)``; it includes the time of earlier sessions of a resumed run.
    """

    nfev: IntArray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    best_fun: FloatArray = field(default_factory=lambda: np.zeros(0))
    time_s: FloatArray = field(default_factory=lambda: np.zeros(0))

    def __post_init__(self) -> None:
        nfev = _readonly(self.nfev, np.int64).reshape(-1)
        best = _readonly(self.best_fun, np.float64).reshape(-1)
        t = _readonly(self.time_s, np.float64).reshape(-1)
        if not (nfev.shape == best.shape == t.shape):
            raise ValueError(
                f"history arrays differ in length: nfev {nfev.shape}, best_fun {best.shape}, "
                f"time_s {t.shape}"
            )
        object.__setattr__(self, "nfev", nfev)
        object.__setattr__(self, "best_fun", best)
        object.__setattr__(self, "time_s", t)

    def __len__(self) -> int:
        return int(self.nfev.shape[0])

    def to_dict(self) -> dict[str, Any]:
        """``{"nfev": [...], "best_fun": [...], "time_s": [...]}`` (non-finite → ``None``)."""
        return {
            "nfev": [int(v) for v in self.nfev],
            "best_fun": [json_float(v) for v in self.best_fun],
            "time_s": [json_float(v) for v in self.time_s],
        }

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> History:
        """Inverse of :meth:`to_dict` (``None`` → NaN)."""

        def floats(key: str) -> FloatArray:
            return np.array([np.nan if v is None else v for v in d.get(key, [])], dtype=float)

        nfev = np.asarray(d.get("nfev", []), dtype=np.int64)
        return cls(nfev, floats("best_fun"), floats("time_s"))


@dataclass(frozen=True, eq=False)
class OptimizeResult:
    """Outcome of :func:`talos_sts.optimize.minimize`.

    Attributes:
        x: best point found, shape ``(dim,)`` (feasible points rank first; among them, lowest
            ``fun``; among infeasible ones, least violation).
        fun: cost at ``x``.
        nfev: number of points the problem evaluated (all batches, including finite-difference
            neighbours and, for resumed runs, those of earlier sessions).
        nit: iterations (SLSQP) or generations (GA, CMA-ES) completed.
        success: whether the solver stopped on its own convergence test with a feasible ``x``.
        message: why it stopped, in words.
        terms: cost breakdown at ``x`` (``{name: value}``; may be empty).
        wall_time_s: wall time of the run (s), summed over the sessions of a resumed run.
        seed: the random seed of the run.
        solver: registry name of the solver (``"slsqp"``, ``"ga"``, ``"cmaes"``).
        history: convergence history (:class:`History`).
        x0: initial guess, shape ``(dim,)``.
        fun0: cost at ``x0`` (NaN if it was never evaluated).
        n_nonfinite: number of evaluated points whose cost or constraints were NaN/inf and were
            replaced by the penalty constant.
        max_violation: largest constraint violation at ``x`` (0 when feasible or unconstrained).
        options: the solver options used, as a plain dict.
    """

    x: FloatArray
    fun: float
    nfev: int
    nit: int
    success: bool
    message: str
    terms: dict[str, float] = field(default_factory=dict)
    wall_time_s: float = 0.0
    seed: int = 0
    solver: str = ""
    history: History = field(default_factory=History)
    x0: FloatArray = field(default_factory=lambda: np.zeros(0))
    fun0: float = math.nan
    n_nonfinite: int = 0
    max_violation: float = 0.0
    options: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        object.__setattr__(self, "x", _readonly(self.x, np.float64).reshape(-1))
        object.__setattr__(self, "x0", _readonly(self.x0, np.float64).reshape(-1))
        object.__setattr__(self, "fun", float(self.fun))
        object.__setattr__(self, "fun0", float(self.fun0))
        object.__setattr__(self, "nfev", int(self.nfev))
        object.__setattr__(self, "nit", int(self.nit))
        object.__setattr__(self, "success", bool(self.success))
        object.__setattr__(self, "terms", {str(k): float(v) for k, v in self.terms.items()})

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict (lists, Python numbers; NaN/inf written as ``None``)."""
        return {
            "solver": self.solver,
            "success": self.success,
            "message": self.message,
            "x": [json_float(v) for v in self.x],
            "fun": json_float(self.fun),
            "nfev": self.nfev,
            "nit": self.nit,
            "terms": {k: json_float(v) for k, v in self.terms.items()},
            "wall_time_s": json_float(self.wall_time_s),
            "seed": self.seed,
            "x0": [json_float(v) for v in self.x0],
            "fun0": json_float(self.fun0),
            "n_nonfinite": self.n_nonfinite,
            "max_violation": json_float(self.max_violation),
            "options": to_jsonable(self.options),
            "history": self.history.to_dict(),
        }

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> OptimizeResult:
        """Rebuild a result from :meth:`to_dict` output (``None`` numbers → NaN)."""

        def num(v: Any) -> float:
            return math.nan if v is None else float(v)

        return cls(
            x=np.array([num(v) for v in d["x"]]),
            fun=num(d["fun"]),
            nfev=int(d["nfev"]),
            nit=int(d["nit"]),
            success=bool(d["success"]),
            message=str(d["message"]),
            terms={k: num(v) for k, v in d.get("terms", {}).items()},
            wall_time_s=num(d.get("wall_time_s", 0.0)),
            seed=int(d.get("seed", 0)),
            solver=str(d.get("solver", "")),
            history=History.from_dict(d.get("history", {})),
            x0=np.array([num(v) for v in d.get("x0", [])]),
            fun0=num(d.get("fun0")),
            n_nonfinite=int(d.get("n_nonfinite", 0)),
            max_violation=num(d.get("max_violation", 0.0)),
            options=dict(d.get("options", {})),
        )

    def __repr__(self) -> str:
        return (
            f"OptimizeResult(solver={self.solver!r}, success={self.success}, fun={self.fun:.6g}, "
            f"nfev={self.nfev}, nit={self.nit}, message={self.message!r})"
        )
