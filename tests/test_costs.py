import numpy as np
import pytest

from talos_sts.costs import (
    CostWeights,
    foot_pitch_term,
    head_term,
    torso_velocity_term,
    total_cost,
    weights_term,
)
from talos_sts.errors import ConfigError


def test_terms_match_hand_computed_sums():
    head = np.array([[[0, 0, 1.0], [0, 0, 1.2]]])  # (1, 2, 3)
    assert head_term(head, np.array([0, 0, 1.5]))[0] == pytest.approx(0.25 + 0.09)
    assert foot_pitch_term(np.array([[0.1, -0.2]]), np.array([[0.0, 0.3]]))[0] == pytest.approx(
        0.14
    )
    assert torso_velocity_term(np.array([[[1.0, 0, 2.0]]]))[0] == pytest.approx(5.0)
    assert weights_term(np.array([[3.0, 4.0]]))[0] == pytest.approx(25.0)


def test_total_cost_is_the_weighted_sum_of_terms():
    k = CostWeights(head=1, foot_pitch=2, torso_vel=3, weights=4)
    j, weighted = total_cost(np.array([[1.0, 1.0, 1.0, 1.0]]), k)
    assert j[0] == pytest.approx(10.0)
    assert weighted.sum() == pytest.approx(j[0])


def test_negative_weights_are_rejected():
    with pytest.raises(ConfigError, match=">= 0"):
        CostWeights(head=-1)
