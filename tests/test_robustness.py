import numpy as np
import pytest

from talos_sts.errors import ConfigError
from talos_sts.pipeline.robustness import (
    DEFAULT_PERTURBATIONS,
    Perturbation,
    check_robustness,
    shifted,
    summary_line,
)
from talos_sts.problem.standup import StandUpConfig, StandUpProblem
from talos_sts.problem.trajectory import builtin_standup


@pytest.fixture(scope="module")
def problem(scene, sim):
    return StandUpProblem(scene, builtin_standup(scene), StandUpConfig(m=4, settle_s=0.3), sim)


def test_unperturbed_replays_reproduce_the_problems_own_cost(problem):
    x = np.array([0.0, 90.0, 90.0, 0.0])
    identity = [
        Perturbation("pull_scale", 1.0),
        Perturbation("pull_shift_s", 0.0),
        Perturbation("friction_scale", 1.0),  # these two run on a copy of the model
        Perturbation("robot_mass_scale", 1.0),
    ]
    j = float(problem.evaluate(x[None]).fun[0])
    checks = check_robustness(problem, x, identity)
    assert [c.perturbation for c in checks] == identity
    for c in checks:
        assert c.fun == pytest.approx(j, rel=1e-9)
    assert len({c.stood for c in checks}) == 1


def test_perturbations_change_the_outcome_they_claim_to(problem):
    x = np.array([0.0, 90.0, 90.0, 0.0])
    j = float(problem.evaluate(x[None]).fun[0])
    checks = check_robustness(problem, x, DEFAULT_PERTURBATIONS)
    assert len(checks) == len(DEFAULT_PERTURBATIONS)
    assert all(c.fun != pytest.approx(j, rel=1e-9) for c in checks)
    text = summary_line(checks)
    assert text.startswith(f"robustness: stood in {sum(c.stood for c in checks)} of 10")


def test_no_pull_fails_every_replay(problem):
    checks = check_robustness(problem, np.zeros(4))
    assert not any(c.stood for c in checks)
    assert summary_line(checks) == "robustness: stood in 0 of 10 perturbed replays"


def test_a_shifted_pull_is_the_same_profile_later():
    t = np.arange(1, 11, dtype=np.float64) * 0.1
    f = np.column_stack([t, 2 * t])
    late = shifted(t, f, 0.2)
    np.testing.assert_allclose(late[2:], f[:-2])
    np.testing.assert_allclose(late[:2], f[[0, 0]])  # held at its first value
    np.testing.assert_allclose(shifted(t, f, -0.2)[-2:], f[[-1, -1]])


@pytest.mark.parametrize(
    ("kind", "value", "match"),
    [
        ("wind", 1.0, "choose pull_scale"),
        ("pull_scale", 0.0, "> 0"),
        ("robot_mass_scale", -1, "> 0"),
    ],
)
def test_bad_perturbations_are_config_errors(kind, value, match):
    with pytest.raises(ConfigError, match=match):
        Perturbation(kind, value)


def test_perturbations_have_readable_labels():
    assert [p.label for p in DEFAULT_PERTURBATIONS][3:6] == [
        "pull x1.2",
        "pull 0.2 s early",
        "pull 0.1 s early",
    ]
    assert Perturbation("pull_shift_s", 0.1).label == "pull 0.1 s late"


def test_the_summary_names_the_failed_replays_only_when_some_stood():
    from talos_sts.pipeline.robustness import RobustnessCheck

    a, b = Perturbation("pull_scale", 0.8), Perturbation("pull_shift_s", 0.1)
    checks = [RobustnessCheck(a, False, 1.0), RobustnessCheck(b, True, 1.0)]
    assert (
        summary_line(checks) == "robustness: stood in 1 of 2 perturbed replays; failed: pull x0.8"
    )
    assert summary_line(checks[1:]) == "robustness: stood in 1 of 1 perturbed replays"
