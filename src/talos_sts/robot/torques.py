"""Joint torques of a rollout and how close they come to TALOS's URDF limits.

A pull that makes the simulated TALOS stand is only worth carrying to the real robot if its
joints can deliver the torques: every servo is force-limited to the URDF effort, so a joint
that sits at its limit is a joint whose position error the real controller would also fail to
correct (or, with limits lifted, that would overheat). This module reports, per joint, the
peak torque against the limit and the time spent at the limit.

The torques are recomputed from the rollout's state and controls, not recorded by MuJoCo:
a position servo's force is ``clip(kp (ctrl - q) - kv qdot, ±effort)``, evaluated from the
state before each step with the control of that step, which is exactly MuJoCo's
``actuator_force`` of the step (tested), at no cost to the rollouts themselves.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from talos_sts.robot.rollout_result import RolloutResult
from talos_sts.robot.scene import TalosScene

#: A joint counts as "at its limit" at or above this fraction of its URDF effort.
AT_LIMIT = 0.99


def joint_torques(scene: TalosScene, result: RolloutResult) -> NDArray[np.float64]:
    """Servo torques (N, T - 1, n_joints) [N m] at the steps after the first.

    Sample k is the torque applied during step k + 1, from the state after step k (so the
    times are ``result.time[:-1]``).
    """
    return servo_torques(scene, result.qpos[:, :-1], result.qvel[:, :-1], result.ctrl[:, 1:])


def servo_torques(
    scene: TalosScene,
    qpos: NDArray[np.float64],
    qvel: NDArray[np.float64],
    ctrl: NDArray[np.float64],
) -> NDArray[np.float64]:
    """Servo torques (..., n_joints) [N m] from states qpos (..., nq), qvel (..., nv) and the
    controls (..., nu) applied from those states."""
    m, nj = scene.model, scene.n_joints
    kp = m.actuator_gainprm[:nj, 0]
    kv = -m.actuator_biasprm[:nj, 2]
    lo, hi = m.actuator_ctrlrange[:nj].T
    target = np.clip(ctrl[..., :nj], lo, hi)
    q = qpos[..., scene.joint_qpos_adr]
    qd = qvel[..., scene.joint_dof_adr]
    limit = scene.torque_limits
    out: NDArray[np.float64] = np.clip(kp * (target - q) - kv * qd, -limit, limit)
    return out


@dataclass(frozen=True)
class JointTorqueUsage:
    """One joint over one rollout: peak |torque| [N m], its URDF limit [N m], the peak as a
    fraction of the limit, and the time [s] spent at the limit (>= ``AT_LIMIT`` of it)."""

    joint: str
    peak: float  # [N m]
    limit: float  # [N m]
    peak_fraction: float
    time_at_limit_s: float

    def to_dict(self) -> dict[str, object]:
        """JSON keys with their units: ``joint, peak_Nm, limit_Nm, peak_fraction,
        time_at_limit_s``."""
        return {
            "joint": self.joint,
            "peak_Nm": self.peak,
            "limit_Nm": self.limit,
            "peak_fraction": self.peak_fraction,
            "time_at_limit_s": self.time_at_limit_s,
        }


def torque_usage(scene: TalosScene, result: RolloutResult, i: int = 0) -> list[JointTorqueUsage]:
    """Per-joint torque usage of rollout ``i`` of ``result``, in actuator order."""
    tau = np.abs(joint_torques(scene, result.take(i))[0])  # (T - 1, n_joints)
    limit = scene.torque_limits
    dt = float(scene.model.opt.timestep)
    at_limit = tau >= AT_LIMIT * limit
    return [
        JointTorqueUsage(
            joint=name,
            peak=float(tau[:, j].max(initial=0.0)),
            limit=float(limit[j]),
            peak_fraction=float(tau[:, j].max(initial=0.0) / limit[j]),
            time_at_limit_s=float(at_limit[:, j].sum() * dt),
        )
        for j, name in enumerate(scene.joint_names)
    ]


def saturated(usage: list[JointTorqueUsage], min_time_s: float = 0.0) -> list[JointTorqueUsage]:
    """The joints that spent more than ``min_time_s`` at their limit, longest first."""
    hot = [u for u in usage if u.time_at_limit_s > min_time_s]
    return sorted(hot, key=lambda u: -u.time_at_limit_s)


def saturated_dicts(usage: list[JointTorqueUsage]) -> list[dict[str, object]]:
    """``saturated_joints`` for JSON: ``[{"joint", "time_at_limit_s", "limit_Nm"}, ...]``,
    longest at the limit first."""
    return [
        {"joint": u.joint, "time_at_limit_s": u.time_at_limit_s, "limit_Nm": u.limit}
        for u in saturated(usage)
    ]


def summary_line(usage: list[JointTorqueUsage], top: int = 4) -> str:
    """E.g. ``"at the torque limit: torso_2_joint 1.20 s (78 N m), ..."`` or ``"no joint ..."``."""
    hot = saturated(usage)
    if not hot:
        worst = max(usage, key=lambda u: u.peak_fraction)
        return (
            f"no joint reached its torque limit (highest: {worst.joint} at "
            f"{100 * worst.peak_fraction:.0f} % of {worst.limit:.0f} N m)"
        )
    parts = [f"{u.joint} {u.time_at_limit_s:.2f} s ({u.limit:.0f} N m)" for u in hot[:top]]
    more = f" and {len(hot) - top} more" if len(hot) > top else ""
    return "at the torque limit: " + ", ".join(parts) + more
