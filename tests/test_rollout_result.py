import numpy as np
import pytest

from talos_sts.errors import SimulationError
from talos_sts.robot.rollout_result import RolloutResult, check_finite, finite_state


def _result(n: int = 3, t: int = 4, stopped_at=None) -> RolloutResult:
    rng = np.random.default_rng(0)
    return RolloutResult(
        time=0.002 * np.arange(1, t + 1, dtype=np.float64),
        sensordata=rng.normal(size=(n, t, 5)),
        qpos=rng.normal(size=(n, t, 7)),
        qvel=rng.normal(size=(n, t, 6)),
        ctrl=rng.normal(size=(n, t, 2)),
        diverged=np.array([False, True, False][:n]),
        stopped_at=stopped_at,
    )


def test_take_returns_one_rollout_as_a_batch_of_one():
    r = _result(stopped_at=np.array([4, 2, 4]))
    one = r.take(1)
    assert one.n == 1
    np.testing.assert_array_equal(one.qpos[0], r.qpos[1])
    assert one.diverged.tolist() == [True]
    assert one.early_stopped.tolist() == [True]
    assert r.early_stopped.tolist() == [False, True, False]


def test_without_an_early_stop_no_rollout_is_early_stopped():
    assert not _result().early_stopped.any()


def test_check_finite_names_the_diverged_rollouts():
    with pytest.raises(SimulationError, match=r"rollouts \[1\] diverged"):
        check_finite(_result())
    check_finite(_result(n=1))  # none diverged: no error


def test_a_state_may_go_to_mujoco_only_when_finite_and_bounded():
    assert finite_state(np.zeros(3))
    assert not finite_state(np.array([0.0, np.nan]))
    assert not finite_state(np.array([2e6]))
