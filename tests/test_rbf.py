"""Tests of the Gaussian RBF force parametrisation (paper eqs. 1-5)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from talos_sts.errors import ConfigError, TrajectoryError
from talos_sts.problem.rbf import (
    RBFBasis,
    default_widths,
    fit_weights,
    gaussian_kernels,
    normalized_basis,
    phase,
    rbf_forces,
    uniform_centers,
)


@pytest.mark.parametrize("m", [1, 2, 6, 20])
@pytest.mark.parametrize("form", ["paper", "standard"])
def test_normalised_basis_is_a_partition_of_unity(m: int, form: str) -> None:
    basis = RBFBasis.uniform(m, width_form=form)  # type: ignore[arg-type]
    x = np.linspace(-0.5, 1.5, 301)  # also outside [0, 1], where raw kernels are tiny
    Phi = basis.phi(x)
    assert Phi.shape == (301, m)
    np.testing.assert_allclose(Phi.sum(axis=1), 1.0, atol=1e-12)
    assert np.all(Phi >= 0.0)


def test_basis_stays_finite_far_from_every_centre() -> None:
    # Narrow kernels: exp underflows to 0 for all j, the softmax form must not divide 0/0.
    Phi = normalized_basis([0.5, 10.0], [0.0, 1.0], [1e-4, 1e-4], "standard")
    assert np.all(np.isfinite(Phi))
    np.testing.assert_allclose(Phi[1], [0.0, 1.0])


def test_eq2_by_hand_equals_the_module_at_a_few_phases() -> None:
    c = [0.0, 0.5, 1.0]
    sigma = [0.02, 0.05, 0.03]  # paper form: divides by 2σ
    w = [10.0, -4.0, 7.0]
    for x in (0.0, 0.13, 0.5, 0.77, 1.0):
        psi = [math.exp(-((x - cj) ** 2) / (2.0 * sj)) for cj, sj in zip(c, sigma, strict=True)]
        f_hand = sum(wj * pj for wj, pj in zip(w, psi, strict=True)) / sum(psi)
        basis = RBFBasis(np.array(c), np.array(sigma), "paper")
        assert basis.forces(w, [x])[0] == pytest.approx(f_hand, rel=1e-13)
        np.testing.assert_allclose(basis.kernels([x])[0], psi, rtol=1e-13)


def test_paper_width_equals_standard_width_squared() -> None:
    x = np.linspace(0.0, 1.0, 57)
    c = uniform_centers(5)
    s_std = np.array([0.1, 0.2, 0.15, 0.3, 0.05])
    paper = gaussian_kernels(x, c, s_std**2, "paper")
    standard = gaussian_kernels(x, c, s_std, "standard")
    np.testing.assert_allclose(paper, standard, rtol=1e-13)
    # With the same number they differ: 2σ versus 2σ².
    assert not np.allclose(gaussian_kernels(x, c, s_std, "paper"), standard)


def test_default_bases_give_the_same_kernels_in_both_forms() -> None:
    x = np.linspace(0.0, 1.0, 41)
    for m in (1, 2, 6, 20):
        np.testing.assert_allclose(
            RBFBasis.uniform(m, "paper").phi(x), RBFBasis.uniform(m, "standard").phi(x)
        )
        np.testing.assert_allclose(default_widths(m, "paper"), default_widths(m, "standard") ** 2)


def test_default_neighbours_cross_at_half_maximum_midway() -> None:
    m = 6
    c = uniform_centers(m)
    midpoint = 0.5 * (c[0] + c[1])
    psi = gaussian_kernels([midpoint], c, default_widths(m, "standard"), "standard")[0]
    assert psi[0] == pytest.approx(0.5)
    assert psi[1] == pytest.approx(0.5)


def test_centres_span_zero_to_one_and_a_single_kernel_sits_in_the_middle() -> None:
    np.testing.assert_allclose(uniform_centers(6), np.linspace(0, 1, 6))
    np.testing.assert_allclose(uniform_centers(2), [0.0, 1.0])
    np.testing.assert_allclose(uniform_centers(1), [0.5])


def test_a_single_kernel_gives_a_constant_force() -> None:
    basis = RBFBasis.uniform(1)
    np.testing.assert_allclose(basis.forces([42.0], np.linspace(0, 1, 11)), 42.0)


def test_least_squares_fit_recovers_known_weights() -> None:
    rng = np.random.default_rng(3)
    for m in (1, 6, 20):
        basis = RBFBasis.uniform(m)
        x = np.linspace(0.0, 1.0, 200)
        w_true = rng.uniform(-100.0, 300.0, m)
        w_fit = basis.fit(basis.forces(w_true, x), x)
        np.testing.assert_allclose(w_fit, w_true, rtol=1e-7, atol=1e-6)


def test_batched_weights_give_one_profile_per_row() -> None:
    basis = RBFBasis.uniform(6)
    x = np.linspace(0.0, 1.0, 33)
    W = np.arange(18.0).reshape(3, 6)
    F = basis.forces(W, x)
    assert F.shape == (3, 33)
    for i in range(3):
        np.testing.assert_allclose(F[i], basis.forces(W[i], x))
    # and the batched fit inverts it
    np.testing.assert_allclose(basis.fit(F, x), W, atol=1e-8)


def test_fit_uses_the_pseudoinverse_solution_of_eq5() -> None:
    x = np.linspace(0, 1, 50)
    Phi = normalized_basis(x, uniform_centers(4), default_widths(4))
    f = np.sin(3 * x) * 50
    w_pinv = np.linalg.solve(Phi.T @ Phi, Phi.T @ f)
    np.testing.assert_allclose(fit_weights(Phi, f), w_pinv, rtol=1e-9)
    np.testing.assert_allclose(rbf_forces(Phi, w_pinv), Phi @ w_pinv)


def test_phase_is_normalised_time_clipped_to_the_motion() -> None:
    np.testing.assert_allclose(phase([0.0, 1.0, 2.0, 3.0, 5.0], 1.0, 3.0), [0, 0, 0.5, 1, 1])
    with pytest.raises(ConfigError):
        phase([0.0], 2.0, 2.0)


@pytest.mark.parametrize("m", [0, -1, 2.5, True])
def test_invalid_number_of_kernels_is_a_config_error(m: object) -> None:
    with pytest.raises(ConfigError):
        RBFBasis.uniform(m)  # type: ignore[arg-type]


def test_invalid_widths_and_forms_are_config_errors() -> None:
    with pytest.raises(ConfigError):
        RBFBasis(np.array([0.0, 1.0]), np.array([0.1, 0.0]))
    with pytest.raises(ConfigError):
        RBFBasis(np.array([0.0, 1.0]), np.array([0.1]))
    with pytest.raises(ConfigError):
        default_widths(3, "gaussian")  # type: ignore[arg-type]


def test_malformed_weights_or_paths_are_trajectory_errors() -> None:
    basis = RBFBasis.uniform(6)
    x = np.linspace(0, 1, 10)
    with pytest.raises(TrajectoryError):
        basis.forces(np.ones(5), x)
    with pytest.raises(TrajectoryError):
        basis.fit(np.ones(9), x)
    with pytest.raises(TrajectoryError):
        basis.fit(np.full(10, np.nan), x)


def test_basis_arrays_are_read_only_copies() -> None:
    c = np.array([0.0, 1.0])
    basis = RBFBasis(c, np.array([0.1, 0.1]))
    c[0] = 5.0
    assert basis.centers[0] == 0.0
    with pytest.raises(ValueError):
        basis.centers[0] = 1.0


def test_the_force_lies_between_the_smallest_and_largest_weight() -> None:
    basis = RBFBasis.uniform(6)
    W = np.random.default_rng(0).uniform(-50.0, 400.0, (20, 6))
    F = basis.forces(W, np.linspace(0, 1, 101))
    hi, lo = W.max(axis=1, keepdims=True), W.min(axis=1, keepdims=True)
    assert np.all(F - hi <= 1e-9)
    assert np.all(lo - F <= 1e-9)


def test_peak_force_constraint_is_phi_w_le_f_max() -> None:
    basis = RBFBasis.uniform(4)
    x = np.linspace(0, 1, 9)
    A, b = basis.peak_force_constraint(x, 300.0, f_min=-10.0)
    assert A.shape == (18, 4) and b.shape == (18,)
    w = np.array([100.0, 350.0, 200.0, -20.0])
    f = basis.forces(w, x)
    np.testing.assert_allclose((A @ w)[:9], f)
    np.testing.assert_array_equal(A @ w <= b, np.concatenate([f <= 300.0, f >= -10.0]))
    with pytest.raises(ConfigError):
        basis.peak_force_constraint(x, 1.0, f_min=2.0)
