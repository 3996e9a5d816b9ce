"""Figures (matplotlib, Agg backend: written to files, never shown)."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from numpy.typing import NDArray

from talos_sts.optimize import OptimizeResult


def plot_convergence(results: Mapping[str, OptimizeResult], path: Path) -> Path:
    """Figure 3 of the paper: best J against evaluations and against wall time, one line per run."""
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.8))
    for label, r in results.items():
        h = r.history
        axes[0].plot(h.nfev, h.best_fun, label=label)
        axes[1].plot(h.time_s, h.best_fun, label=label)
    for ax, xl in zip(axes, ("function evaluations", "wall time [s]"), strict=True):
        ax.set_xlabel(xl)
        ax.set_ylabel("best cost J")
        ax.set_yscale("log")
        ax.grid(True, alpha=0.3)
    axes[0].legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_force_profiles(
    profiles: Mapping[str, tuple[NDArray[np.float64], NDArray[np.float64]]], path: Path
) -> Path:
    """Figure 4: pull per hand [N] over time [s]; ``profiles[label] = (time (T,), force (T,))``."""
    fig, ax = plt.subplots(figsize=(7, 3.8))
    for label, (t, f) in profiles.items():
        ax.plot(t, f, label=label)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("pull per hand [N]")
    ax.grid(True, alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_angles(
    time: NDArray[np.float64],
    series: Mapping[str, Mapping[str, NDArray[np.float64]]],
    path: Path,
    ylabel: str = "angle [deg]",
) -> Path:
    """One panel per joint; ``series[line_label][joint] = values (T,)`` sharing ``time`` [s]."""
    joints = list(next(iter(series.values())))
    n = len(joints)
    fig, axes = plt.subplots(2, (n + 1) // 2, figsize=(11, 5.5), squeeze=False)
    for ax, joint in zip(axes.flat, joints, strict=False):
        for label, s in series.items():
            if joint in s:
                ax.plot(time[: len(s[joint])], s[joint], label=label)
        ax.set_title(joint)
        ax.set_xlabel("time [s]")
        ax.set_ylabel(ylabel)
        ax.grid(True, alpha=0.3)
    axes.flat[0].legend(fontsize=8)
    for ax in list(axes.flat)[n:]:
        ax.axis("off")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path
