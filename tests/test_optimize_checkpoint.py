"""Tests of checkpointing, resuming and interrupting the population solvers."""

from __future__ import annotations

import pickle
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import pytest

from talos_sts.errors import SolverError
from talos_sts.optimize import (
    CMAESOptions,
    Evaluation,
    FunctionProblem,
    GAOptions,
    OptimizeResult,
    minimize,
)
from talos_sts.optimize.checkpoint import save_checkpoint
from talos_sts.optimize.problem import rosenbrock

FloatArray = npt.NDArray[np.float64]

OPTIONS: dict[str, Any] = {
    "ga": GAOptions(pop_size=12, max_gen=25),
    "cmaes": CMAESOptions(popsize=8, max_gen=40),
}
POPULATION_SOLVERS = list(OPTIONS)


class Interrupting:
    """Rosenbrock that raises KeyboardInterrupt (like Ctrl-C) once ``after`` points are done."""

    def __init__(self, after: int | None) -> None:
        self.after = after
        self.done = 0

    def __call__(self, X: FloatArray) -> Evaluation:
        if self.after is not None and self.done >= self.after:
            raise KeyboardInterrupt
        self.done += X.shape[0]
        return Evaluation(rosenbrock(X))


def _counted(after: int | None = None, dim: int = 3) -> tuple[FunctionProblem, Interrupting]:
    fn = Interrupting(after)
    return FunctionProblem(fn, lower=[-2.0] * dim, upper=[2.0] * dim, x0=[-1.0] * dim), fn


def _problem(after: int | None = None, dim: int = 3) -> FunctionProblem:
    return _counted(after, dim)[0]


def _assert_same_run(a: OptimizeResult, b: OptimizeResult) -> None:
    np.testing.assert_array_equal(a.x, b.x)
    assert (a.fun, a.nfev, a.nit, a.success, a.message) == (
        b.fun,
        b.nfev,
        b.nit,
        b.success,
        b.message,
    )
    np.testing.assert_array_equal(a.history.nfev, b.history.nfev)
    np.testing.assert_array_equal(a.history.best_fun, b.history.best_fun)
    assert a.fun0 == b.fun0


@pytest.mark.parametrize("solver", POPULATION_SOLVERS)
def test_a_checkpoint_is_written_after_every_generation(solver: str, tmp_path: Path) -> None:
    path = tmp_path / "run" / f"{solver}.pkl"  # the folder is created
    r = minimize(_problem(), solver, seed=3, options=OPTIONS[solver], checkpoint=path)
    payload = pickle.loads(path.read_bytes())
    assert payload["fingerprint"]["solver"] == solver
    assert payload["recorder"]["nfev"] == r.nfev
    assert payload["recorder"]["nit"] == r.nit
    assert [p.name for p in path.parent.iterdir()] == [path.name]  # no temporary files left


@pytest.mark.parametrize("solver", POPULATION_SOLVERS)
def test_resume_after_interrupt_equals_an_uninterrupted_run(solver: str, tmp_path: Path) -> None:
    path = tmp_path / "ckpt.pkl"
    full = minimize(_problem(), solver, seed=7, options=OPTIONS[solver])

    cut = minimize(_problem(after=70), solver, seed=7, options=OPTIONS[solver], checkpoint=path)
    assert not cut.success and cut.message.startswith("interrupted")
    assert cut.nfev < full.nfev

    saved_nfev = pickle.loads(path.read_bytes())["recorder"]["nfev"]
    assert 0 < saved_nfev <= cut.nfev

    problem, counter = _counted()
    resumed = minimize(
        problem, solver, seed=7, options=OPTIONS[solver], checkpoint=path, resume=True
    )
    _assert_same_run(resumed, full)
    assert counter.done == full.nfev - saved_nfev  # it really continued, not restarted
    assert resumed.wall_time_s >= 0.0


@pytest.mark.parametrize("solver", POPULATION_SOLVERS)
def test_interrupt_returns_the_best_of_the_points_evaluated(solver: str) -> None:
    problem, counter = _counted(after=50)
    r = minimize(problem, solver, seed=1, options=OPTIONS[solver])
    assert not r.success and r.message.startswith("interrupted")
    assert r.nfev == counter.done
    assert r.fun == r.history.best_fun[-1] <= r.fun0
    assert r.fun == pytest.approx(float(rosenbrock(r.x[None, :])[0]))


def test_a_finished_run_can_be_extended_to_more_generations(tmp_path: Path) -> None:
    path = tmp_path / "ga.pkl"
    short = GAOptions(pop_size=12, max_gen=10, stall_generations=None)
    long = GAOptions(pop_size=12, max_gen=20, stall_generations=None)
    minimize(_problem(), "ga", seed=2, options=short, checkpoint=path)
    extended = minimize(_problem(), "ga", seed=2, options=long, checkpoint=path, resume=True)
    _assert_same_run(extended, minimize(_problem(), "ga", seed=2, options=long))
    assert extended.nit == 20


def test_resume_without_a_checkpoint_file_starts_afresh(tmp_path: Path) -> None:
    path = tmp_path / "missing.pkl"
    a = minimize(
        _problem(), "cmaes", seed=4, options=OPTIONS["cmaes"], checkpoint=path, resume=True
    )
    _assert_same_run(a, minimize(_problem(), "cmaes", seed=4, options=OPTIONS["cmaes"]))
    assert path.exists()


def test_resume_of_a_completed_run_returns_the_same_result(tmp_path: Path) -> None:
    path = tmp_path / "done.pkl"
    a = minimize(_problem(), "cmaes", seed=4, options=OPTIONS["cmaes"], checkpoint=path)
    b = minimize(
        _problem(), "cmaes", seed=4, options=OPTIONS["cmaes"], checkpoint=path, resume=True
    )
    _assert_same_run(a, b)


def test_a_checkpoint_of_another_solver_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "c.pkl"
    minimize(_problem(), "ga", seed=0, options=GAOptions(pop_size=6, max_gen=2), checkpoint=path)
    with pytest.raises(SolverError, match=r"written by solver 'ga'.*this run uses 'cmaes'"):
        minimize(_problem(), "cmaes", seed=0, checkpoint=path, resume=True)


def test_a_checkpoint_of_another_dimension_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "c.pkl"
    opts = GAOptions(pop_size=6, max_gen=2)
    minimize(_problem(dim=3), "ga", seed=0, options=opts, checkpoint=path)
    with pytest.raises(SolverError, match=r"dimension 3.*dimension 4"):
        minimize(_problem(dim=4), "ga", seed=0, options=opts, checkpoint=path, resume=True)


def test_a_checkpoint_with_other_seed_or_options_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "c.pkl"
    opts = GAOptions(pop_size=6, max_gen=2)
    minimize(_problem(), "ga", seed=0, options=opts, checkpoint=path)
    with pytest.raises(SolverError, match="seed"):
        minimize(_problem(), "ga", seed=1, options=opts, checkpoint=path, resume=True)
    with pytest.raises(SolverError, match="option pop_size"):
        minimize(
            _problem(),
            "ga",
            seed=0,
            options=GAOptions(pop_size=8, max_gen=2),
            checkpoint=path,
            resume=True,
        )


def test_an_unreadable_checkpoint_is_a_solver_error(tmp_path: Path) -> None:
    path = tmp_path / "c.pkl"
    path.write_bytes(b"not a pickle")
    with pytest.raises(SolverError, match="cannot read checkpoint"):
        minimize(_problem(), "ga", checkpoint=path, resume=True)
    save_checkpoint(path, {"something": "else"})
    with pytest.raises(SolverError, match="not a talos-sts solver checkpoint"):
        minimize(_problem(), "ga", checkpoint=path, resume=True)


def test_slsqp_cannot_resume(tmp_path: Path) -> None:
    with pytest.raises(SolverError, match="cannot resume"):
        minimize(_problem(), "slsqp", checkpoint=tmp_path / "c.pkl", resume=True)


def test_an_interrupted_write_keeps_the_previous_checkpoint(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    path = tmp_path / "c.pkl"
    save_checkpoint(path, {"generation": 1})

    def broken_dump(*args: Any, **kwargs: Any) -> None:
        raise KeyboardInterrupt

    monkeypatch.setattr(pickle, "dump", broken_dump)
    with pytest.raises(KeyboardInterrupt):
        save_checkpoint(path, {"generation": 2})
    monkeypatch.undo()
    assert pickle.loads(path.read_bytes()) == {"generation": 1}
    assert [p.name for p in tmp_path.iterdir()] == ["c.pkl"]
