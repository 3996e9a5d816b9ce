"""The paper's cost terms (eqs. 6-10) as pure functions of rollout sensor arrays.

Sums run over sensor samples taken every ``cost_dt`` seconds (the paper sums over its time
steps; a fixed sample rate keeps the K weights independent of the simulation timestep).
All inputs are batched: N rollouts x S samples.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from talos_sts.config import check_fields

#: The paper's four terms (eq. 6), always part of J.
TERM_NAMES = ("head", "foot_pitch", "torso_vel", "weights")
#: Terms beyond the paper, part of J only when their weight is > 0 (default 0: the paper's J).
EXTRA_TERM_NAMES = ("torque", "hand_contact")
ALL_TERM_NAMES = TERM_NAMES + EXTRA_TERM_NAMES
#: Unweighted cost terms keyed by name: name -> (N,) array, one value per rollout (what
#: :meth:`talos_sts.problem.standup.StandUpProblem.terms_of` returns).
CostTerms = Mapping[str, NDArray[np.float64]]

#: A servo torque above this fraction of its URDF limit is penalised by the torque term.
TORQUE_FREE_FRACTION = 0.9


@dataclass(frozen=True)
class CostWeights:
    """K1..K4 of eq. (6), and K5, K6 of two terms beyond the paper.

    K1..K4 defaults make the four weighted terms of the same order at a typical assisted
    stand-up of the default scenario (head ~ 10, foot pitch ~ 0.3, torso velocity ~ 30 and
    weights ~ 1e5 N^2 before weighting), so none swamps the others. ``torque`` (K5) and
    ``hand_contact`` (K6) are 0 by default, which is the paper's J; set them to look for a pull
    the real robot can deliver (no joint pinned at its torque limit, no hand on the floor).
    Each K must be in [0, 1e6] (finite).
    """

    head: float = 1.0
    foot_pitch: float = 20.0
    torso_vel: float = 0.2
    weights: float = 2.0e-5
    torque: float = 0.0
    hand_contact: float = 0.0

    def __post_init__(self) -> None:
        check_fields(self)  # every K finite, in [0, 1e6] (talos_sts.config.RANGES)

    def values(self) -> tuple[float, ...]:
        """K of every term, in ``ALL_TERM_NAMES`` order."""
        return tuple(float(getattr(self, n)) for n in ALL_TERM_NAMES)

    @property
    def active(self) -> tuple[str, ...]:
        """The terms of J: the paper's four, then the extra terms with a weight > 0."""
        return TERM_NAMES + tuple(n for n in EXTRA_TERM_NAMES if getattr(self, n) > 0)

    def labels(self) -> tuple[str, ...]:
        """``K1*f1_head`` ... for the active terms (numbers fixed by ``ALL_TERM_NAMES``)."""
        return tuple(
            f"K{ALL_TERM_NAMES.index(n) + 1}*f{ALL_TERM_NAMES.index(n) + 1}_{n}"
            for n in self.active
        )

    def as_array(self) -> NDArray[np.float64]:
        """K of the active terms, shape ``(len(active),)``."""
        return np.array([getattr(self, n) for n in self.active], dtype=float)


def head_term(head_pos: NDArray[np.float64], desired: NDArray[np.float64]) -> NDArray[np.float64]:
    """f1 (eq. 7): sum over samples of |p_H - p_H,d|^2 [m^2]; head_pos (N, S, 3) -> (N,)."""
    return np.sum((head_pos - desired) ** 2, axis=(1, 2))


def foot_pitch_term(*pitches: NDArray[np.float64]) -> NDArray[np.float64]:
    """f2 (eq. 8): sum over samples (and feet) of theta^2 [rad^2]; each (N, S) -> (N,)."""
    return np.sum([np.sum(p**2, axis=1) for p in pitches], axis=0)


def torso_velocity_term(torso_vel: NDArray[np.float64]) -> NDArray[np.float64]:
    """f3 (eq. 9): sum over samples of |v_T|^2 [m^2/s^2]; torso_vel (N, S, 3) -> (N,)."""
    return np.sum(torso_vel**2, axis=(1, 2))


def weights_term(weights: NDArray[np.float64]) -> NDArray[np.float64]:
    """f4 (eq. 10): sum of squared RBF weights [N^2]; weights (N, m) -> (N,)."""
    return np.sum(weights**2, axis=1)


def torque_term(torque_fraction: NDArray[np.float64]) -> NDArray[np.float64]:
    """f5: sum over samples and joints of max(0, |tau|/limit - 0.9)^2 [-]; (N, S, n_joints) ->
    (N,). Zero while every servo stays under 90 % of its URDF effort; a joint pinned at its limit
    for 1 s adds 1 (at 100 Hz)."""
    excess = np.maximum(0.0, np.abs(torque_fraction) - TORQUE_FREE_FRACTION)
    return np.sum(excess**2, axis=(1, 2))


def hand_contact_term(*touch: NDArray[np.float64]) -> NDArray[np.float64]:
    """f6: sum over samples (and hands) of the hands' contact normal force [N]; each (N, S) ->
    (N,). A hand's only contacts are the floor's (or the chair's): TALOS pushing itself up."""
    return np.sum([np.sum(t, axis=1) for t in touch], axis=0)


def terms_array(terms: CostTerms, names: Sequence[str]) -> NDArray[np.float64]:
    """The terms ``names`` of ``terms`` as the columns of an (N, len(names)) array, in that
    order.

    Raises:
        KeyError: a name of ``names`` that ``terms`` lacks (the message lists both).
    """
    missing = [n for n in names if n not in terms]
    if missing:
        raise KeyError(f"cost terms {', '.join(missing)} missing; have {', '.join(terms)}")
    return np.column_stack([terms[n] for n in names])


def total_cost(terms: CostTerms, k: CostWeights) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """J (eq. 6) and the weighted terms K_n f_n: terms by name, each (N,) -> (N,), (N, n_terms),
    the columns the active terms of ``k`` in order (the paper's four, then the extras with
    K > 0)."""
    weighted = terms_array(terms, k.active) * k.as_array()
    return weighted.sum(axis=1), weighted
