"""The TALOS-on-a-chair scene, built at run time from the URDF of ``example-robot-data``.

Frame: world x points forward (the way TALOS faces), z up, the origin on the floor midway between
the ankles of the seated pose. The chair is behind the feet (-x).

Robot: TALOS v2, the current hardware, by default: ``talos_full_v2.urdf`` (93.3 kg; torso
200 N m, arm joints 1-4 100/100/70/70 N m, knee 300 N m, as PAL's talos_description and MuJoCo
Menagerie's pal_talos). Its 12 finger linkage joints play no part in standing up and are held
still (removed, so the finger links are welded to the gripper). ``talos_reduced`` is TALOS's
first version (v1 arms 44.6/22.3/17.9/17.9 N m, torso 78 N m, 90.3 kg), kept as an option.
Mass and every limit come from the URDF.

Pull: ``pull_direction="helper"`` (default) is a person in front who holds both hands and pulls
toward their own shoulders, forward and level-or-up by construction (:mod:`talos_sts.robot.helper`);
a mocap body ``helper`` carries the pull direction as its orientation, set every step.
``"forearm"`` is the paper's literal reading: the pull acts along each forearm (elbow to
wrist) and turns with it, so with hanging arms it points down.

Collision: by default the URDF's collision meshes are dropped and replaced by primitives (sole
boxes that match TALOS's feet, capsules for pelvis, thighs, torso and forearms, spheres for head
and hands), because mesh-mesh contact is several times slower and gives noisy foot contact.
``collision="mesh"`` keeps the URDF's collision meshes instead. Visual meshes are kept in both
cases (geom group 1, no contact) for rendering. The robot collides with the world (floor and
chair) only, never with itself.
"""

from __future__ import annotations

import dataclasses
import importlib.metadata
import logging
import math
import re
import shutil
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path

import mujoco
import numpy as np
from numpy.typing import NDArray

from talos_sts.config import check_fields
from talos_sts.errors import ConfigError, ModelError
from talos_sts.robot.balance import BalanceConfig
from talos_sts.robot.helper import PULL_DIRECTIONS, HelperConfig, PullPlan, plan_pull
from talos_sts.robot.kinematics import (
    SIDES,
    SOLE_HALF_LENGTH,
    aim_arms,
    com_ahead_of_soles,
    feet_fixed_qpos,
)

log = logging.getLogger(__name__)

URDF_VARIANTS = ("talos_full_v2", "talos_reduced")
ROBOT_NAMES = {"talos_full_v2": "TALOS v2", "talos_reduced": "TALOS v1"}
COLLISION_MODELS = ("primitives", "mesh")
# talos_full_v2's gripper linkage: driven by the gripper motor through mimic joints in the real
# robot; held still here (a rigid hand), as in talos_reduced.
FINGER_JOINT_SUFFIXES = (
    "inner_double_joint",
    "fingertip_1_joint",
    "fingertip_2_joint",
    "motor_single_joint",
    "inner_single_joint",
    "fingertip_3_joint",
)

# contype/conaffinity bits: the robot touches the world but never itself.
_ROBOT_BITS = (2, 1)
_WORLD_BITS = (1, 2)

# Joint-group gains. kp [N m/rad] is chosen so that the URDF effort limit is reached at a
# tracking error of about 0.05-0.1 rad: stiff tracking, as TALOS's position mode, while the
# limit (not the gain) decides what a joint can do. kv [N m s/rad] damps the servo.
DEFAULT_GAINS: dict[str, tuple[float, float]] = {
    "leg": (3000.0, 150.0),
    "torso": (1500.0, 75.0),
    "arm": (400.0, 20.0),
    "wrist": (60.0, 3.0),
    "head": (80.0, 4.0),
    "gripper": (10.0, 0.5),
}


def joint_group(name: str) -> str:
    """The gain group of a TALOS joint name (``leg``, ``torso``, ``arm``, ``wrist``, ...)."""
    if name.startswith("leg_"):
        return "leg"
    if name.startswith("torso_"):
        return "torso"
    if name.startswith("head_"):
        return "head"
    if name.startswith("gripper_"):
        return "gripper"
    if name.startswith("arm_"):
        return "wrist" if int(name.split("_")[2]) >= 5 else "arm"
    raise ModelError(f"joint {name!r} is not a TALOS joint name")


@dataclass(frozen=True)
class SceneConfig:
    """Everything that defines the simulated scene. Lengths in metres, angles in degrees.

    Every field's valid range is in :data:`talos_sts.config.RANGES` (checked on construction).
    """

    urdf_variant: str = "talos_full_v2"
    collision: str = "primitives"
    # The default seat puts TALOS's thighs horizontal (its knee is only 0.43 m above the sole,
    # so a human's 0.45 m chair would be a high seat): seat top = hip height - thigh radius.
    seat_height: float = 0.36
    seat_depth: float = 0.42
    # How far the seat's front edge is behind the knee [m] (thighs overhang the edge a little).
    seat_front_behind_knee: float = 0.12
    # Feet a little behind the knees, as people place them to rise: shank tilted back [deg].
    shank_tilt_deg: float = 15.0
    # Arm posture [deg]. With the helper's pull the shoulders are aimed at the helper's
    # shoulders (the hands are held) and seated_shoulder_flexion_deg is not used; the elbow
    # stays a little bent, as a person's held arm. With the forearm pull both apply: on v1
    # (torso pitch 78 N m, arms 9.5 kg each) arms held higher fold the trunk forward.
    seated_shoulder_flexion_deg: float = 20.0
    seated_elbow_flexion_deg: float = 15.0
    timestep: float = 0.002
    friction: float = 1.0
    hand_force_max: float = 600.0  # [N] per hand; the pull actuator's ctrl range
    gains: tuple[tuple[str, float, float], ...] = tuple((k, *v) for k, v in DEFAULT_GAINS.items())
    armature: float = 0.05  # [kg m^2] reflected rotor inertia on every joint, for stiff servos
    pull_direction: str = "helper"
    helper: HelperConfig = field(default_factory=HelperConfig)
    # TALOS's own balance (talos_sts.robot.balance): "off" is open loop, "com" corrects the ankle
    # and hip targets from the measured centre of mass once the feet bear the weight.
    balance: BalanceConfig = field(default_factory=BalanceConfig)

    def __post_init__(self) -> None:
        check_fields(self)  # finite and within talos_sts.config.RANGES["SceneConfig"]
        if self.urdf_variant not in URDF_VARIANTS:
            raise ConfigError(
                f"unknown urdf_variant {self.urdf_variant!r}; choose {', '.join(URDF_VARIANTS)}"
            )
        if self.pull_direction not in PULL_DIRECTIONS:
            raise ConfigError(
                f"unknown pull_direction {self.pull_direction!r}; choose "
                f"{', '.join(PULL_DIRECTIONS)}"
            )
        if self.collision not in COLLISION_MODELS:
            raise ConfigError(
                f"unknown collision model {self.collision!r}; choose {', '.join(COLLISION_MODELS)}"
            )
        groups = [g for g, _, _ in self.gains]
        if sorted(groups) != sorted(DEFAULT_GAINS):
            raise ConfigError(
                f"SceneConfig.gains must name each of the groups {', '.join(DEFAULT_GAINS)} "
                f"once; got {', '.join(groups) or 'none'}"
            )

    def gain(self, group: str) -> tuple[float, float]:
        """(kp [N m/rad], kv [N m s/rad]) of a joint group."""
        for g, kp, kv in self.gains:
            if g == group:
                return kp, kv
        raise ConfigError(f"unknown gain group {group!r}; choose {', '.join(DEFAULT_GAINS)}")


def talos_data_dir() -> Path:
    """The ``robots`` folder of the installed ``example-robot-data`` (holds ``talos_data``)."""
    try:
        dist = importlib.metadata.distribution("example-robot-data")
    except importlib.metadata.PackageNotFoundError as exc:
        raise ModelError(
            "the PyPI package 'example-robot-data' is not installed; "
            "run 'pip install example-robot-data' (make setup does it)"
        ) from exc
    for f in dist.files or ():
        if str(f).endswith("talos_data/robots/talos_reduced.urdf"):
            return Path(str(dist.locate_file(f))).parents[2]
    raise ModelError("example-robot-data is installed but holds no talos_data/robots/*.urdf")


def example_robot_data_version() -> str:
    return importlib.metadata.version("example-robot-data")


def _load_urdf_spec(variant: str) -> mujoco.MjSpec:
    robots = talos_data_dir()
    path = robots / "talos_data" / "robots" / f"{variant}.urdf"
    text = path.read_text()
    # MuJoCo's URDF parser rejects Gazebo extensions and knows no ROS package:// URIs.
    text = re.sub(r"<gazebo.*?</gazebo>", "", text, flags=re.S)
    # talos_full_v2 writes package:/// (three slashes) where talos_reduced writes package://.
    text = re.sub(r"package:/+example-robot-data/robots/", f"{robots}/", text)
    text = re.sub(
        r"(<robot[^>]*>)",
        r'\1<mujoco><compiler discardvisual="false" strippath="false"/></mujoco>',
        text,
        count=1,
    )
    try:
        spec = mujoco.MjSpec.from_string(text)
    except Exception as exc:  # MuJoCo raises ValueError with its parser message
        raise ModelError(f"MuJoCo could not load {path}: {exc}") from exc
    # A body whose joint is deleted is welded to its parent: the finger links become rigid.
    fingers = {j.name for j in spec.joints if j.name.endswith(FINGER_JOINT_SUFFIXES)}
    # ... and their mimic couplings, which the URDF import made equality constraints, go too.
    for eq in [e for e in spec.equalities if {e.name1, e.name2} & fingers]:
        spec.delete(eq)
    for j in [j for j in spec.joints if j.name in fingers]:
        spec.delete(j)
    return spec


def _quat_z_to(direction: NDArray[np.float64]) -> NDArray[np.float64]:
    """Unit quaternion (w, x, y, z) that rotates +z onto ``direction`` (3,)."""
    d = direction / np.linalg.norm(direction)
    z = np.array([0.0, 0.0, 1.0])
    axis = np.cross(z, d)
    s = np.linalg.norm(axis)
    if s < 1e-12:
        return np.array([1.0, 0, 0, 0]) if d[2] > 0 else np.array([0.0, 1, 0, 0])
    angle = math.atan2(s, float(d @ z))
    q = np.empty(4)
    q[0] = math.cos(angle / 2)
    q[1:] = axis / s * math.sin(angle / 2)
    return q


def _quat_from_xyaxes(x: list[float], y: list[float]) -> NDArray[np.float64]:
    """Quaternion of a frame whose x and y axes are given (as MJCF's ``xyaxes``)."""
    xa = np.asarray(x, dtype=float) / np.linalg.norm(x)
    ya = np.asarray(y, dtype=float)
    ya = ya - (ya @ xa) * xa
    ya /= np.linalg.norm(ya)
    mat = np.column_stack([xa, ya, np.cross(xa, ya)])
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, mat.ravel())
    return q


@dataclass(frozen=True)
class SensorSlice:
    name: str
    start: int
    dim: int


@dataclass
class TalosScene:
    """A compiled scene and the indices every other module needs.

    ``joint_names`` are the URDF's actuated joints in actuator order; ``ctrl`` is
    ``[joint targets [rad] (n_joints,), pull magnitude per hand [N] (2,)]``.
    """

    config: SceneConfig
    spec: mujoco.MjSpec
    model: mujoco.MjModel
    joint_names: tuple[str, ...]
    seated_qpos: NDArray[np.float64]
    standing_qpos: NDArray[np.float64]
    standing_ankle_offset: float  # [rad] TALOS's lean back that balances it standing
    sensors: dict[str, SensorSlice] = field(default_factory=dict)

    @property
    def n_joints(self) -> int:
        return len(self.joint_names)

    @property
    def robot_name(self) -> str:
        """``"TALOS v2"`` or ``"TALOS v1"``."""
        return ROBOT_NAMES[self.config.urdf_variant]

    @property
    def has_helper(self) -> bool:
        """Does the pull come from a helper in front (a mocap body carries its direction)?"""
        return self.config.pull_direction == "helper"

    def pull_plan(self, targets: NDArray[np.float64]) -> PullPlan:
        """The helper's planned pull along joint targets (T, n_joints) [rad]."""
        return plan_pull(
            self.model,
            self.joint_names,
            targets,
            self.config.helper,
            (self.seated_head_height, self.standing_head_height),
        )

    @property
    def nu(self) -> int:
        return int(self.model.nu)

    @property
    def force_actuator_ids(self) -> tuple[int, int]:
        return (self.n_joints, self.n_joints + 1)

    @cached_property
    def joint_qpos_adr(self) -> NDArray[np.int64]:
        m = self.model
        return np.array([m.jnt_qposadr[m.joint(n).id] for n in self.joint_names])

    @cached_property
    def joint_dof_adr(self) -> NDArray[np.int64]:
        m = self.model
        return np.array([m.jnt_dofadr[m.joint(n).id] for n in self.joint_names])

    @cached_property
    def joint_ranges(self) -> NDArray[np.float64]:
        """(n_joints, 2) URDF joint ranges [rad]."""
        m = self.model
        return np.array([m.jnt_range[m.joint(n).id] for n in self.joint_names])

    @cached_property
    def torque_limits(self) -> NDArray[np.float64]:
        """(n_joints,) URDF effort limits [N m]."""
        m = self.model
        return np.array([m.actuator_forcerange[i, 1] for i in range(self.n_joints)])

    @property
    def robot_mass(self) -> float:
        """TALOS's mass [kg] (the chair excluded)."""
        return float(self.model.body_subtreemass[self.model.body("base_link").id])

    def joint_index(self, name: str) -> int:
        try:
            return self.joint_names.index(name)
        except ValueError:
            raise ModelError(
                f"no joint {name!r}; TALOS joints are {', '.join(self.joint_names)}"
            ) from None

    def targets_of(self, qpos: NDArray[np.float64]) -> NDArray[np.float64]:
        """Joint targets (n_joints,) that hold the configuration ``qpos`` (nq,)."""
        return np.asarray(qpos[self.joint_qpos_adr], dtype=float)

    def sensor(self, sensordata: NDArray[np.float64], name: str) -> NDArray[np.float64]:
        """One named sensor from sensordata (..., nsensordata) -> (..., dim)."""
        s = self.sensors[name]
        return sensordata[..., s.start : s.start + s.dim]

    @cached_property
    def standing_head_height(self) -> float:
        return self.head_pos_at(self.standing_qpos)[2]

    @cached_property
    def seated_head_height(self) -> float:
        return self.head_pos_at(self.seated_qpos)[2]

    def head_pos_at(self, qpos: NDArray[np.float64]) -> NDArray[np.float64]:
        d = mujoco.MjData(self.model)
        d.qpos[:] = qpos
        mujoco.mj_forward(self.model, d)
        return np.array(d.site("head").xpos)

    def export_mjcf(self, out_dir: Path) -> Path:
        """Write the scene as ``talos_sts_scene.xml`` plus its meshes under ``out_dir``."""
        out_dir = Path(out_dir).resolve()
        spec = self.spec.copy()
        robots = talos_data_dir()
        for mesh in spec.meshes:
            src = Path(mesh.file)
            dst = out_dir / "meshes" / src.relative_to(robots / "talos_data" / "meshes")
            dst.parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(src, dst)
            mesh.file = str(dst)
        spec.compile()
        # Mesh paths relative to the XML file, so the folder can be moved or shared.
        xml = spec.to_xml().replace(f'"{out_dir}/', '"')
        path = out_dir / "talos_sts_scene.xml"
        path.write_text(xml)
        return path


def _add_collision_primitives(spec: mujoco.MjSpec) -> None:
    def geom(body: str, name: str, **kw: object) -> None:
        g = spec.body(body).add_geom()
        g.name = name
        g.contype, g.conaffinity = _ROBOT_BITS
        g.group = 3
        g.rgba = [0.9, 0.4, 0.1, 0.4]
        for k, v in kw.items():
            setattr(g, k, v)

    cap, box, sph = (
        mujoco.mjtGeom.mjGEOM_CAPSULE,
        mujoco.mjtGeom.mjGEOM_BOX,
        mujoco.mjtGeom.mjGEOM_SPHERE,
    )
    geom(
        "base_link",
        "pelvis_col",
        type=cap,
        size=[0.09, 0.10, 0],
        pos=[-0.04, 0, -0.22],
        quat=[0.7071068, 0.7071068, 0, 0],
    )
    geom("torso_2_link", "torso_col", type=cap, size=[0.13, 0.12, 0], pos=[-0.02, 0, 0.18])
    geom("head_2_link", "head_col", type=sph, size=[0.12, 0, 0], pos=[0.02, 0, 0.12])
    for side in SIDES:
        geom(
            f"leg_{side}_3_link",
            f"thigh_{side}_col",
            type=cap,
            size=[0.07, 0, 0],
            fromto=[0, 0, -0.06, 0, 0, -0.34],
        )
        geom(
            f"leg_{side}_6_link",
            f"sole_{side}_col",
            type=box,
            size=[SOLE_HALF_LENGTH, 0.067, 0.012],
            pos=[-0.006, 0, -0.095],
        )
        geom(
            f"arm_{side}_4_link",
            f"forearm_{side}_col",
            type=cap,
            size=[0.045, 0, 0],
            fromto=[0, 0, -0.02, -0.02, 0, -0.24],
        )
        geom(
            f"arm_{side}_7_link", f"hand_{side}_col", type=sph, size=[0.05, 0, 0], pos=[0, 0, -0.1]
        )


def _segment_lengths(model: mujoco.MjModel) -> dict[str, float]:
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


def _balanced_ankle_offset(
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


THIGH_RADIUS = 0.07  # [m] of the thigh capsules that rest on the seat


def build_scene(config: SceneConfig | None = None) -> TalosScene:
    """Compile the TALOS-on-a-chair scene. Takes about 0.5 s; compile once and reuse."""
    config = config or SceneConfig()
    spec = _load_urdf_spec(config.urdf_variant)
    spec.modelname = "talos_sts"
    spec.compiler.fusestatic = False
    spec.option.timestep = config.timestep
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    # MuJoCo's "auto" picks dense Jacobians below 60 DoF, but TALOS's branchy tree (two legs,
    # two arms, head on a torso) makes them mostly zeros: sparse steps ~25 % faster in CPU time
    # with results equal to 1e-11 m (README, Performance). Pyramidal cones or a looser solver
    # tolerance were faster too but change outcomes, so they are not used.
    spec.option.jacobian = mujoco.mjtJacobian.mjJAC_SPARSE
    spec.body("base_link").add_freejoint(name="root")

    joint_names = tuple(j.name for j in spec.joints if j.type == mujoco.mjtJoint.mjJNT_HINGE)
    for j in spec.joints:
        if j.type == mujoco.mjtJoint.mjJNT_HINGE:
            j.armature = config.armature
            j.damping = [0.5, 0.0, 0.0]  # [N m s/rad] light viscous joint friction

    for g in spec.geoms:
        is_collision = g.contype != 0 or g.conaffinity != 0
        if is_collision:
            if config.collision == "primitives":
                g.contype, g.conaffinity = 0, 0
                g.group = 4  # hidden, kept so the mesh option shares one asset list
            else:
                g.contype, g.conaffinity = _ROBOT_BITS
                g.group = 3
        else:
            g.group = 1
    if config.collision == "primitives":
        _add_collision_primitives(spec)
        # Drop the unused collision meshes: they cost compile time and memory.
        for g in [g for g in spec.geoms if g.group == 4]:
            spec.delete(g)

    _add_sites(spec)
    _add_world(spec, config)
    helper = config.pull_direction == "helper"
    if helper:
        _add_helper(spec, config.helper)
    _add_actuators(spec, config, joint_names)
    sensors = _add_sensors(spec, helper)

    model = spec.compile()
    legs = _segment_lengths(model)
    seated_targets = seated_joint_targets(config, legs)
    ankle_offset = _balanced_ankle_offset(model, config)
    standing_targets = standing_joint_targets(config, ankle_offset)
    if config.pull_direction == "helper":
        # The hands are held: aim both arms at the helper's shoulders, seated and standing.
        # Arms held forward move the standing centre of mass, so balance again, then re-aim.
        h = config.helper
        seated_targets = aim_arms(model, seated_targets, h.shoulder_start_m)
        for _ in range(2):
            standing_targets = aim_arms(model, standing_targets, h.shoulder_end_m)
            arms = {k: v for k, v in standing_targets.items() if k.startswith("arm_")}
            ankle_offset = _balanced_ankle_offset(model, config, arms)
            standing_targets = {**standing_joint_targets(config, ankle_offset), **arms}
        standing_targets = aim_arms(model, standing_targets, h.shoulder_end_m)
    seated = feet_fixed_qpos(model, seated_targets)
    standing = feet_fixed_qpos(model, standing_targets)

    # The chair goes under the seated pelvis: seat top at seat_height, front edge behind the knee.
    d = mujoco.MjData(model)
    d.qpos[:] = seated
    mujoco.mj_forward(model, d)
    knee_x = float(np.mean([d.xpos[model.body(f"leg_{s}_4_link").id][0] for s in SIDES]))
    front = knee_x - config.seat_front_behind_knee
    seat = spec.body("chair")
    seat.pos = [front - config.seat_depth / 2, 0.0, 0.0]
    model = spec.compile()

    scene = TalosScene(config, spec, model, joint_names, seated, standing, ankle_offset)
    scene.sensors = {
        s.name: SensorSlice(s.name, int(model.sensor_adr[s.id]), int(model.sensor_dim[s.id]))
        for s in (model.sensor(i) for i in range(model.nsensor))
    }
    assert set(scene.sensors) == set(sensors)
    _add_keyframes(scene)
    return scene


def _add_keyframes(scene: TalosScene) -> None:
    spec = scene.spec
    for name, qpos in (("seated", scene.seated_qpos), ("standing", scene.standing_qpos)):
        key = spec.add_key()
        key.name = name
        key.qpos = qpos.tolist()
        key.ctrl = np.concatenate([scene.targets_of(qpos), [0.0, 0.0]]).tolist()
        if scene.has_helper:
            h = scene.config.helper
            x, z = h.shoulder_start_m if name == "seated" else h.shoulder_end_m
            key.mpos = [x, 0.0, z]
            key.mquat = [math.cos(math.pi / 4), 0.0, math.sin(math.pi / 4), 0.0]
    scene.model = spec.compile()


def _add_sites(spec: mujoco.MjSpec) -> None:
    def site(
        body: str,
        name: str,
        pos: list[float],
        quat: list[float] | None = None,
        size: list[float] | None = None,
        box: bool = False,
    ) -> None:
        s = spec.body(body).add_site()
        s.name = name
        s.pos = pos
        if quat is not None:
            s.quat = quat
        if box:
            s.type = mujoco.mjtGeom.mjGEOM_BOX
        s.size = size or [0.01, 0.01, 0.01]
        s.group = 5

    site("head_2_link", "head", [0.0, 0.0, 0.0])
    site("torso_2_link", "torso", [0.0, 0.0, 0.0])
    site("base_link", "base", [0.0, 0.0, 0.0])
    for side in SIDES:
        # The sole site: bottom face centre of the sole box, sized to catch its contacts.
        site(
            f"leg_{side}_6_link",
            f"sole_{side}",
            [-0.006, 0, -0.1074],
            size=[0.115, 0.07, 0.02],
            box=True,
        )
        wrist = np.asarray(spec.body(f"arm_{side}_5_link").pos, dtype=float)
        # The pull acts at the wrist along the forearm (elbow -> wrist), so it rotates with it.
        site(f"arm_{side}_4_link", f"pull_{side}", wrist.tolist(), quat=_quat_z_to(wrist).tolist())
        # Sized past the hand's 5 cm collision sphere so its touch sensor sees the hand's
        # contacts (a hand on the floor is a failure the verdict and an optional cost see).
        site(f"arm_{side}_7_link", f"hand_{side}", [0.0, 0.0, -0.1], size=[0.07, 0.0, 0.0])


def _add_world(spec: mujoco.MjSpec, config: SceneConfig) -> None:
    world = spec.worldbody
    tex = spec.add_texture()
    tex.name = "grid"
    tex.type = mujoco.mjtTexture.mjTEXTURE_2D
    tex.builtin = mujoco.mjtBuiltin.mjBUILTIN_CHECKER
    tex.rgb1, tex.rgb2 = [0.82, 0.84, 0.86], [0.70, 0.72, 0.75]
    tex.width = tex.height = 512
    mat = spec.add_material()
    mat.name = "floor"
    mat.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = "grid"
    mat.texrepeat = [8, 8]
    floor = world.add_geom()
    floor.name = "floor"
    floor.type = mujoco.mjtGeom.mjGEOM_PLANE
    floor.size = [5, 5, 0.1]
    floor.material = "floor"
    floor.contype, floor.conaffinity = _WORLD_BITS
    floor.friction = [config.friction, 0.005, 0.0001]
    light = world.add_light()
    light.pos = [0.5, -1.0, 3.0]
    light.dir = [-0.2, 0.3, -1.0]
    light.castshadow = True

    chair = world.add_body()
    chair.name = "chair"
    thick = 0.04
    seat = chair.add_geom()
    seat.name = "seat"
    seat.type = mujoco.mjtGeom.mjGEOM_BOX
    seat.size = [config.seat_depth / 2, 0.25, thick / 2]
    seat.pos = [0, 0, config.seat_height - thick / 2]
    seat.rgba = [0.55, 0.35, 0.2, 1]
    seat.contype, seat.conaffinity = _WORLD_BITS
    seat.friction = [config.friction, 0.005, 0.0001]
    for sx in (-1, 1):
        for sy in (-1, 1):
            leg = chair.add_geom()
            leg.type = mujoco.mjtGeom.mjGEOM_BOX
            leg.size = [0.02, 0.02, (config.seat_height - thick) / 2]
            leg.pos = [
                sx * (config.seat_depth / 2 - 0.03),
                sy * 0.22,
                (config.seat_height - thick) / 2,
            ]
            leg.rgba = [0.45, 0.28, 0.15, 1]
            leg.contype = leg.conaffinity = 0
            leg.group = 1
    s = chair.add_site()
    s.name = "seat_top"
    s.type = mujoco.mjtGeom.mjGEOM_BOX
    s.size = [config.seat_depth / 2 + 0.01, 0.26, 0.03]
    s.pos = [0, 0, config.seat_height]
    s.group = 5
    cam = world.add_camera()
    cam.name = "side"
    cam.pos = [0.4, -3.0, 1.0]
    cam.quat = _quat_from_xyaxes([1.0, 0.0, 0.0], [0.0, 0.25, 1.0]).tolist()


def _add_helper(spec: mujoco.MjSpec, helper: HelperConfig) -> None:
    """The helper's shoulders, a mocap body moved every step; its site's +z is the pull's
    direction (the pull actuators act along it: a site transmission with this refsite)."""
    body = spec.worldbody.add_body()
    body.name = "helper"
    body.mocap = True
    x, z = helper.shoulder_start_m
    body.pos = [x, 0.0, z]
    body.quat = [math.cos(math.pi / 4), 0.0, math.sin(math.pi / 4), 0.0]  # +z forward
    s = body.add_site()
    s.name = "helper_pull"
    s.size = [0.03, 0.03, 0.03]
    s.rgba = [0.2, 0.5, 0.9, 1.0]
    s.group = 5  # hidden: the report draws the pull as arrows at the hands


def _add_actuators(spec: mujoco.MjSpec, config: SceneConfig, joint_names: tuple[str, ...]) -> None:
    for name in joint_names:
        j = spec.joint(name)
        kp, kv = config.gain(joint_group(name))
        a = spec.add_actuator()
        a.name = name  # the URDF's joint name: the same name in ctrl, CSVs and keyframes
        a.target = name
        a.trntype = mujoco.mjtTrn.mjTRN_JOINT
        a.set_to_position(kp=kp, kv=kv)
        a.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
        a.ctrlrange = list(j.range)
        a.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
        effort = float(j.actfrcrange[1]) if j.actfrclimited else 1e3
        a.forcerange = [-effort, effort]
        # The servo carries the URDF's effort limit. The joint's own actuator-force clamp goes:
        # it would clamp the sum of all actuators' forces at the joint, the helper's pull
        # included, as if an external pull were limited by the motor.
        j.actfrclimited = mujoco.mjtLimited.mjLIMITED_FALSE
    for side in SIDES:
        a = spec.add_actuator()
        a.name = f"pull_{side}"
        a.target = f"pull_{side}"
        a.trntype = mujoco.mjtTrn.mjTRN_SITE
        if config.pull_direction == "helper":
            # Force along the helper site's +z (world), applied at the wrist.
            a.refsite = "helper_pull"
        a.gear = [0, 0, 1, 0, 0, 0]
        a.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
        a.ctrlrange = [0.0, config.hand_force_max]
        a.gainprm[0] = 1.0


def _add_sensors(spec: mujoco.MjSpec, helper: bool) -> list[str]:
    S = mujoco.mjtSensor
    OBJ = mujoco.mjtObj
    items: list[tuple[str, int, int, str]] = [
        ("head_pos", S.mjSENS_FRAMEPOS, OBJ.mjOBJ_SITE, "head"),
        ("torso_vel", S.mjSENS_FRAMELINVEL, OBJ.mjOBJ_SITE, "torso"),
        ("base_pos", S.mjSENS_FRAMEPOS, OBJ.mjOBJ_SITE, "base"),
        ("base_quat", S.mjSENS_FRAMEQUAT, OBJ.mjOBJ_SITE, "base"),
        ("com_pos", S.mjSENS_SUBTREECOM, OBJ.mjOBJ_BODY, "base_link"),
        ("com_vel", S.mjSENS_SUBTREELINVEL, OBJ.mjOBJ_BODY, "base_link"),
        ("seat_touch", S.mjSENS_TOUCH, OBJ.mjOBJ_SITE, "seat_top"),
    ]
    if helper:
        items.append(("helper_pos", S.mjSENS_FRAMEPOS, OBJ.mjOBJ_SITE, "helper_pull"))
    # The pull's direction (unit, world frame): the helper site's +z, or the forearm's.
    pull_frame = "helper_pull" if helper else None
    for side in SIDES:
        items += [
            (f"foot_{side}_pos", S.mjSENS_FRAMEPOS, OBJ.mjOBJ_SITE, f"sole_{side}"),
            (f"foot_{side}_xaxis", S.mjSENS_FRAMEXAXIS, OBJ.mjOBJ_SITE, f"sole_{side}"),
            (f"foot_{side}_touch", S.mjSENS_TOUCH, OBJ.mjOBJ_SITE, f"sole_{side}"),
            (f"hand_{side}_pos", S.mjSENS_FRAMEPOS, OBJ.mjOBJ_SITE, f"hand_{side}"),
            (f"hand_{side}_touch", S.mjSENS_TOUCH, OBJ.mjOBJ_SITE, f"hand_{side}"),
            (f"pull_{side}_dir", S.mjSENS_FRAMEZAXIS, OBJ.mjOBJ_SITE, pull_frame or f"pull_{side}"),
            (f"pull_{side}_force", S.mjSENS_ACTUATORFRC, OBJ.mjOBJ_ACTUATOR, f"pull_{side}"),
        ]
    for name, stype, otype, obj in items:
        s = spec.add_sensor()
        s.name = name
        s.type = stype
        s.objtype = otype
        s.objname = obj
    return [n for n, *_ in items]


def scene_summary(scene: TalosScene) -> dict[str, object]:
    """Model facts for ``talos-sts model-info`` (JSON-ready)."""
    m = scene.model
    joints = [
        {
            "name": n,
            "range_rad": [float(v) for v in scene.joint_ranges[i]],
            "torque_limit_Nm": float(scene.torque_limits[i]),
            "kp": scene.config.gain(joint_group(n))[0],
            "kv": scene.config.gain(joint_group(n))[1],
        }
        for i, n in enumerate(scene.joint_names)
    ]
    return {
        "robot": scene.robot_name,
        "urdf_variant": scene.config.urdf_variant,
        "pull_direction": scene.config.pull_direction,
        "effort_table_Nm": {
            n: float(t) for n, t in zip(scene.joint_names, scene.torque_limits, strict=True)
        },
        "example_robot_data_version": example_robot_data_version(),
        "mujoco_version": mujoco.__version__,
        "collision": scene.config.collision,
        "total_mass_kg": scene.robot_mass,
        "nq": int(m.nq),
        "nv_dof": int(m.nv),
        "n_actuated_joints": scene.n_joints,
        "timestep_s": float(m.opt.timestep),
        "seat_height_m": scene.config.seat_height,
        "seated_head_height_m": scene.seated_head_height,
        "standing_head_height_m": scene.standing_head_height,
        "joints": joints,
        "actuators": [m.actuator(i).name for i in range(m.nu)],
        "sensors": {k: v.dim for k, v in scene.sensors.items()},
        "config": dataclasses.asdict(scene.config),
    }
