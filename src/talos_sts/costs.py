"""The paper's cost terms (eqs. 6-10) as pure functions of rollout sensor arrays.

Sums run over sensor samples taken every ``cost_dt`` seconds (the paper sums over its time
steps; a fixed sample rate keeps the K weights independent of the simulation timestep).
All inputs are batched: N rollouts x S samples.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from talos_sts.errors import ConfigError

TERM_NAMES = ("head", "foot_pitch", "torso_vel", "weights")


@dataclass(frozen=True)
class CostWeights:
    """K1..K4 of eq. (6). Defaults make the four weighted terms of the same order at a typical
    assisted stand-up of the default scenario (head ~ 10, foot pitch ~ 0.3, torso velocity ~ 30
    and weights ~ 1e5 N^2 before weighting), so none swamps the others."""

    head: float = 1.0
    foot_pitch: float = 20.0
    torso_vel: float = 0.2
    weights: float = 2.0e-5

    def __post_init__(self) -> None:
        if min(self.head, self.foot_pitch, self.torso_vel, self.weights) < 0:
            raise ConfigError("cost weights K must be >= 0 (eq. 6)")

    def as_array(self) -> NDArray[np.float64]:
        return np.array([self.head, self.foot_pitch, self.torso_vel, self.weights])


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


def total_cost(
    terms: NDArray[np.float64], k: CostWeights
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """J (eq. 6) and the weighted terms K_n f_n: terms (N, 4) -> (N,), (N, 4)."""
    weighted = terms * k.as_array()
    return weighted.sum(axis=1), weighted
