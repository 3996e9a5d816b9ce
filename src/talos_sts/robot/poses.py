"""TALOS's two poses on the chair: seated (thighs on the seat, feet flat) and standing, each as
joint targets, with the ankle offset that keeps the standing centre of mass over the soles."""

from __future__ import annotations

import math

import mujoco

from talos_sts.errors import ConfigError
from talos_sts.robot.kinematics import (
    com_ahead_of_soles,
)
from talos_sts.robot.scene import SceneConfig

THIGH_RADIUS = 0.07  # [m] of the thigh capsules that rest on the seat


def segment_lengths(model: mujoco.MjModel) -> dict[str, float]:
    """Leg geometry [m] read off the compiled model at the zero pose (legs straight)."""
    d = mujoco.MjData(model)
    mujoco.mj_forward(model, d)
    hip = d.xpos[model.body("leg_left_3_link").id]
    knee = d.xpos[model.body("leg_left_4_link").id]
    ankle = d.xpos[model.body("leg_left_5_link").id]
    sole = d.site("sole_left").xpos
    base = d.xpos[model.body("base_link").id]
    return {
        "thigh": float(hip[2] - knee[2]),
        "shank": float(knee[2] - ankle[2]),
        "ankle_to_sole": float(ankle[2] - sole[2]),
        "base_to_hip": float(base[2] - hip[2]),
        "base_to_sole": float(base[2] - sole[2]),
    }


def seated_joint_targets(config: SceneConfig, legs: dict[str, float]) -> dict[str, float]:
    """Joint angles [rad] of the seated pose for a seat ``config.seat_height`` high.

    The thigh slope follows from the seat: hip height = seat + thigh radius, knee height =
    ankle-to-sole + shank cos(tilt); the feet are flat and ``shank_tilt_deg`` behind the knee.
    """
    from talos_sts.robot.sagittal import talos_targets_from_sagittal

    beta = math.radians(config.shank_tilt_deg)
    knee_h = legs["ankle_to_sole"] + legs["shank"] * math.cos(beta)
    hip_h = config.seat_height + THIGH_RADIUS
    s = (knee_h - hip_h) / legs["thigh"]
    if abs(s) > 0.9:
        raise ConfigError(
            f"seat_height {config.seat_height} m cannot be reached with TALOS's legs "
            f"(knee {knee_h:.2f} m above the sole); choose 0.25..0.5 m"
        )
    alpha = math.asin(s)  # thigh slope, knee above hip when > 0
    sag = talos_targets_from_sagittal(
        ankle=beta,
        knee=math.pi / 2 + alpha + beta,
        hip=math.pi / 2 + alpha,
        trunk=0.0,
        shoulder=math.radians(config.seated_shoulder_flexion_deg),
        elbow=math.radians(config.seated_elbow_flexion_deg),
    )
    return {k: float(v) for k, v in sag.items()}


def standing_joint_targets(config: SceneConfig, ankle_offset: float = 0.0) -> dict[str, float]:
    """Joint angles [rad] of upright standing, legs straight, arms as in the seated pose."""
    from talos_sts.robot.sagittal import talos_targets_from_sagittal

    sag = talos_targets_from_sagittal(
        0.0,
        0.0,
        0.0,
        0.0,
        math.radians(config.seated_shoulder_flexion_deg),
        math.radians(config.seated_elbow_flexion_deg),
        ankle_offset=ankle_offset,
    )
    return {k: float(v) for k, v in sag.items()}


def balanced_ankle_offset(
    model: mujoco.MjModel, config: SceneConfig, arms: dict[str, float] | None = None
) -> float:
    """Ankle pitch [rad] that puts the standing centre of mass over the middle of the soles,
    with the arm angles ``arms`` [rad] (default: the config's).

    The centre of mass's x is nearly linear in the lean, so a few secant steps converge.
    """
    d = mujoco.MjData(model)

    def com_ahead(offset: float) -> float:
        return com_ahead_of_soles(
            model, {**standing_joint_targets(config, offset), **(arms or {})}, d
        )

    a, b = 0.0, 0.1
    fa, fb = com_ahead(a), com_ahead(b)
    for _ in range(6):
        if abs(fb) < 1e-5 or fb == fa:
            break
        a, b, fa = b, b - fb * (b - a) / (fb - fa), fb
        fb = com_ahead(b)
    return b
