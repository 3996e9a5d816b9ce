"""Simulate less (problem.early_stop): a fallen candidate leaves the batch, one that does not fall
is simulated fully and bit for bit as without early stop; J stays finite and deterministic."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from talos_sts.errors import ConfigError
from talos_sts.problem.standup import StandUpConfig, StandUpProblem
from talos_sts.problem.trajectory import builtin_standup
from talos_sts.robot.balance import BalanceConfig
from talos_sts.robot.early_stop import EARLY_STOP_PENALTY, EarlyStop, early_stop_penalty
from talos_sts.robot.scene import TalosScene
from talos_sts.robot.sim import Simulator

STEPS = 400


def _seated_batch(scene: TalosScene) -> tuple[np.ndarray, np.ndarray]:
    """Seated targets; no pull (TALOS stays seated) and 800 N per hand (pulled off the chair)."""
    targets = np.tile(scene.targets_of(scene.seated_qpos), (STEPS, 1))
    force = np.stack([np.full((STEPS, 2), f) for f in (0.0, 800.0)])
    return targets, force


def _check_mixed(sim: Simulator, es: EarlyStop) -> None:
    targets, force = _seated_batch(sim.scene)
    plain = sim.rollout(targets, force)
    r = sim.rollout(targets, force, early_stop=es)
    assert r.sensordata.shape == plain.sensordata.shape and r.qpos.shape == plain.qpos.shape
    assert r.stopped_at is not None and plain.stopped_at is None
    assert r.stopped_at[0] == STEPS and 0 < r.stopped_at[1] < STEPS
    assert r.early_stopped.tolist() == [False, True]
    # the one that stays seated: the same rollout, bit for bit
    for a, b in ((r.sensordata, plain.sensordata), (r.qpos, plain.qpos), (r.ctrl, plain.ctrl)):
        assert np.array_equal(a[0], b[0])
    # the fallen one: the same up to its stop, then its last values held; the time runs on
    s = int(r.stopped_at[1])
    assert np.array_equal(r.sensordata[1, :s], plain.sensordata[1, :s])
    assert np.all(r.sensordata[1, s:] == r.sensordata[1, s - 1])
    assert np.all(r.qpos[1, s:] == r.qpos[1, s - 1])
    assert np.array_equal(r.time, plain.time)
    assert not r.diverged.any()


def test_a_fallen_rollout_stops_and_one_that_does_not_fall_is_the_plain_rollout(scene, sim):
    es = EarlyStop.of(scene)
    _check_mixed(sim, es)
    # deterministic across calls and thread counts
    targets, force = _seated_batch(scene)
    a = sim.rollout(targets, force, early_stop=es)
    with Simulator(scene, nthread=1) as one:
        b = one.rollout(targets, force, early_stop=es)
    assert a.stopped_at is not None and b.stopped_at is not None
    assert np.array_equal(a.sensordata, b.sensordata)
    assert np.array_equal(a.stopped_at, b.stopped_at)
    assert a.take(1).early_stopped.tolist() == [True]


def test_the_balance_controllers_chunks_stop_early_too(scene):
    on = BalanceConfig(mode="com")
    balanced = dataclasses.replace(scene, config=dataclasses.replace(scene.config, balance=on))
    with Simulator(balanced) as sim:
        _check_mixed(sim, dataclasses.replace(EarlyStop.of(scene), chunk_steps=7))


@pytest.fixture(scope="module")
def problems(scene, sim):
    traj = builtin_standup(scene)
    cfg = StandUpConfig(m=4, settle_s=0.5)
    full = StandUpProblem(scene, traj, cfg, sim)
    early = StandUpProblem(scene, traj, dataclasses.replace(cfg, early_stop=True), sim)
    return full, early


def test_j_of_a_candidate_that_does_not_fall_is_exact_and_a_fallen_one_is_finite(problems):
    full, early = problems
    X = np.array([[0.0, 0.0, 0.0, 0.0], [200.0, 200.0, 200.0, 200.0]])
    a, b = full.evaluate(X), early.evaluate(X)
    stopped = early.last_stopped_at
    assert stopped is not None and stopped[0] == early.n_steps and stopped[1] < early.n_steps
    assert b.fun[0] == a.fun[0]  # no pull: TALOS does not fall on this plain path
    np.testing.assert_array_equal(b.terms[0], a.terms[0])
    assert np.all(np.isfinite(b.fun))
    # J on the held series plus the penalty; deterministic, whatever the batch
    penalty = early_stop_penalty(stopped, early.n_steps)
    np.testing.assert_allclose(b.fun, b.terms.sum(axis=1) + penalty, rtol=1e-12)
    assert b.fun[1] == early.evaluate(X[1:]).fun[0] == early.evaluate(X).fun[1]
    assert early.steps_simulated > 0
    # the verdict's rollout is never stopped early
    sim_full = early.simulate(X)
    assert sim_full.stopped_at is None
    assert np.array_equal(sim_full.sensordata, full.simulate(X).sensordata)


def test_the_penalty_ranks_a_later_failure_better():
    p = early_stop_penalty(np.array([100, 500, 900, 1000]), 1000)
    assert np.all(np.diff(p) < 0) and p[-1] == 0.0
    assert p[0] == pytest.approx(0.9 * EARLY_STOP_PENALTY)


def test_early_stop_is_validated_like_the_other_fields():
    assert StandUpConfig().early_stop is False
    with pytest.raises(ConfigError, match="early_stop"):
        StandUpConfig(early_stop="yes")  # type: ignore[arg-type]
