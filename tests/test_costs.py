import numpy as np
import pytest

from talos_sts.errors import ConfigError
from talos_sts.problem.costs import (
    ALL_TERM_NAMES,
    TERM_NAMES,
    CostWeights,
    foot_pitch_term,
    head_term,
    torso_velocity_term,
    total_cost,
    weights_term,
)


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
    j, weighted = total_cost({n: np.ones(1) for n in TERM_NAMES}, k)
    assert j[0] == pytest.approx(10.0)
    assert weighted.sum() == pytest.approx(j[0])


def test_negative_weights_are_rejected():
    with pytest.raises(ConfigError, match=">= 0"):
        CostWeights(head=-1)


def test_the_torque_term_is_zero_below_90_percent_and_counts_time_pinned_at_the_limit():
    from talos_sts.problem.costs import torque_term

    frac = np.zeros((2, 100, 3))
    frac[0] = 0.89  # every joint under 90 %: free
    frac[1, :, 1] = -1.0  # one joint pinned at its limit (either sign) for 100 samples
    np.testing.assert_allclose(torque_term(frac), [0.0, 1.0])


def test_the_hand_contact_term_sums_both_hands_normal_forces():
    from talos_sts.problem.costs import hand_contact_term

    left, right = np.array([[0.0, 10.0, 5.0]]), np.array([[1.0, 0.0, 0.0]])
    np.testing.assert_allclose(hand_contact_term(left, right), [16.0])


def test_extra_terms_join_j_only_with_a_positive_weight_and_keep_their_numbers():
    assert CostWeights().labels() == (
        "K1*f1_head", "K2*f2_foot_pitch", "K3*f3_torso_vel", "K4*f4_weights",
    )  # fmt: skip
    assert CostWeights(hand_contact=0.1).labels()[-1] == "K6*f6_hand_contact"
    k = CostWeights(torque=5.0, hand_contact=0.1)
    assert k.active[-2:] == ("torque", "hand_contact")
    j, weighted = total_cost({n: np.ones(1) for n in ALL_TERM_NAMES}, k)
    np.testing.assert_allclose(weighted[0, 4:], [5.0, 0.1])
    assert j[0] == pytest.approx(weighted.sum())


def test_terms_are_keyed_by_name_whatever_their_order():
    from talos_sts.problem.costs import terms_array

    k = CostWeights(head=1, foot_pitch=2, torso_vel=3, weights=4, torque=5)
    terms = {"torque": np.array([1.0]), "weights": np.array([10.0])}
    terms |= {"torso_vel": np.array([100.0]), "foot_pitch": np.array([0.0])}
    terms["head"] = np.array([1000.0])
    j, weighted = total_cost(terms, k)
    np.testing.assert_array_equal(weighted[0], [1000.0, 0.0, 300.0, 40.0, 5.0])
    assert j[0] == pytest.approx(1345.0)
    np.testing.assert_array_equal(terms_array(terms, ("weights", "head")), [[10.0, 1000.0]])
    with pytest.raises(KeyError, match="hand_contact"):
        total_cost(terms, CostWeights(hand_contact=1.0))
