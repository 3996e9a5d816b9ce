"""Checkpoints of population solvers (GA, CMA-ES): write after each generation, resume later.

A checkpoint is a pickle of a dict holding

* ``fingerprint``: what the run was (solver, problem bounds/``x0``/constraints, seed, options);
* ``recorder``: the evaluation bookkeeping (counts, best point, history, elapsed time);
* ``state``: the solver's own state: the pymoo algorithm or the ``cma`` strategy object, which
  carry their random generators, plus the solver loop's counters.

Resuming from it continues the very same random stream, so a run that is stopped and resumed
ends with the same ``x``, ``fun``, ``nfev``, ``nit`` and history (up to wall times) as one that
ran without a break. The file is replaced atomically (temporary file in the same directory, then
:func:`os.replace`), so an interrupt or crash while writing leaves the previous checkpoint
intact.

Security: a pickle can run code when loaded. Only resume checkpoints you wrote yourself.
"""

from __future__ import annotations

import logging
import os
import pickle
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from talos_sts.errors import SolverError

if TYPE_CHECKING:
    from talos_sts.optimize.base import Recorder
    from talos_sts.optimize.problem import ProblemSpec

__all__ = [
    "CHECKPOINT_FORMAT",
    "Checkpointer",
    "load_checkpoint",
    "make_fingerprint",
    "save_checkpoint",
]

logger = logging.getLogger(__name__)

#: Bumped whenever the payload layout changes; older files are refused with a clear message.
CHECKPOINT_FORMAT = 1


def make_fingerprint(
    solver: str, spec: ProblemSpec, seed: int, options: Mapping[str, Any]
) -> dict[str, Any]:
    """What must match between a checkpoint and the run that resumes it.

    ``options`` should already exclude the fields a resumed run may change (run lengths).
    """
    return {
        "format": CHECKPOINT_FORMAT,
        "solver": solver,
        "dim": spec.dim,
        "lower": spec.lower.tolist(),
        "upper": spec.upper.tolist(),
        "x0": spec.x0.tolist(),
        "n_constraints": spec.n_constraints,
        "A_ub": spec.A_ub.tolist(),
        "b_ub": spec.b_ub.tolist(),
        "seed": int(seed),
        "options": dict(options),
    }


def save_checkpoint(path: str | os.PathLike[str], payload: Mapping[str, Any]) -> None:
    """Pickle ``payload`` to ``path`` atomically (temporary file + :func:`os.replace`)."""
    from talos_sts.io import atomic_file  # fsync, usual file mode, temp file removed on error

    with atomic_file(path, "wb") as fh:
        pickle.dump(dict(payload), fh, protocol=pickle.HIGHEST_PROTOCOL)


def _describe_mismatch(found: Mapping[str, Any], expected: Mapping[str, Any]) -> str:
    if found.get("solver") != expected.get("solver"):
        return (
            f"it was written by solver {found.get('solver')!r}, "
            f"this run uses {expected.get('solver')!r}"
        )
    if found.get("dim") != expected.get("dim"):
        return (
            f"it is for a problem of dimension {found.get('dim')}, "
            f"this problem has dimension {expected.get('dim')}"
        )
    keys = sorted(set(found) | set(expected))
    diffs = []
    for k in keys:
        a, b = found.get(k), expected.get(k)
        if k == "options" and isinstance(a, Mapping) and isinstance(b, Mapping):
            for o in sorted(set(a) | set(b)):
                if a.get(o) != b.get(o):
                    diffs.append(f"option {o}: checkpoint {a.get(o)!r}, this run {b.get(o)!r}")
        elif k in ("lower", "upper", "x0", "A_ub", "b_ub"):
            if not np.array_equal(np.asarray(a), np.asarray(b)):
                diffs.append(f"problem {k} differs")
        elif a != b:
            diffs.append(f"{k}: checkpoint {a!r}, this run {b!r}")
    return "; ".join(diffs) if diffs else "unknown difference"


def load_checkpoint(
    path: str | os.PathLike[str], expected_fingerprint: Mapping[str, Any]
) -> dict[str, Any]:
    """Read a checkpoint and check that it belongs to this run.

    Raises:
        SolverError: if the file cannot be read, has another format, or was written for a
            different solver, problem, seed or options (the message says which).
    """
    p = Path(path)
    try:
        with open(p, "rb") as fh:
            payload = pickle.load(fh)
    except (OSError, pickle.UnpicklingError, EOFError, AttributeError, ImportError) as exc:
        raise SolverError(
            f"cannot read checkpoint {p} ({type(exc).__name__}: {exc}); "
            "delete it or run with resume=False"
        ) from exc
    if not isinstance(payload, dict) or "fingerprint" not in payload:
        raise SolverError(f"{p} is not a talos-sts solver checkpoint; delete it or pick another")
    found = payload["fingerprint"]
    if found.get("format") != CHECKPOINT_FORMAT:
        raise SolverError(
            f"checkpoint {p} has format {found.get('format')!r}, this version reads "
            f"{CHECKPOINT_FORMAT}; rerun without resume"
        )
    if found != dict(expected_fingerprint):
        why = _describe_mismatch(found, expected_fingerprint)
        raise SolverError(
            f"cannot resume from checkpoint {p}: {why}. Use the same solver, problem, seed and "
            "options as the run that wrote it, or run with resume=False to start afresh"
        )
    return payload


class Checkpointer:
    """Writes and restores one run's checkpoint; given to a solver by ``minimize``.

    Args:
        path: checkpoint file.
        fingerprint: from :func:`make_fingerprint`.
        resume: if true, :meth:`load` restores from ``path`` when it exists (a missing file means
            a fresh start, so the same command can be used to start and to continue a run).
    """

    def __init__(
        self, path: str | os.PathLike[str], fingerprint: Mapping[str, Any], resume: bool
    ) -> None:
        self.path = Path(path)
        self.fingerprint = dict(fingerprint)
        self.resume = bool(resume)

    def load(self, recorder: Recorder) -> Any | None:
        """Restore ``recorder`` and return the solver state, or ``None`` for a fresh start."""
        if not self.resume:
            return None
        if not self.path.exists():
            logger.info("no checkpoint at %s yet; starting a fresh run", self.path)
            return None
        payload = load_checkpoint(self.path, self.fingerprint)
        recorder.load_state_dict(payload["recorder"])
        logger.info(
            "resumed from %s after %d evaluations (%d generations)",
            self.path,
            recorder.nfev,
            recorder.nit,
        )
        return payload["state"]

    def save(self, recorder: Recorder, state: Any) -> None:
        """Write the recorder's and the solver's state."""
        save_checkpoint(
            self.path,
            {
                "fingerprint": self.fingerprint,
                "recorder": recorder.state_dict(),
                "state": state,
            },
        )
