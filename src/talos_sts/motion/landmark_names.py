"""The landmarks talos-sts needs and the marker names each is known by in common marker sets
(Vicon Plug-in Gait, CAST, OpenCap, Motive, CMU and others), with name normalisation. A data
table: :mod:`.landmarks` matches a recording's markers against it."""

from __future__ import annotations

from typing import Final

from talos_sts.robot.kinematics import SIDES as KINEMATIC_SIDES

SIDES: Final[tuple[str, ...]] = KINEMATIC_SIDES  # one list: talos_sts.robot.kinematics


SIDED_LANDMARKS: Final[tuple[str, ...]] = (
    "toe",
    "heel",
    "ankle",
    "knee",
    "hip",
    "trochanter",
    "asis",
    "psis",
    "shoulder",
    "elbow",
    "wrist",
)


MIDLINE_LANDMARKS: Final[tuple[str, ...]] = (
    "pelvis",
    "lower_spine",
    "t10",
    "sternum",
    "c7",
    "clavicle",
    "neck",
    "head",
)


#: Every landmark name a table may hold.
LANDMARKS: Final[tuple[str, ...]] = (
    tuple(f"{side}_{name}" for side in SIDES for name in SIDED_LANDMARKS) + MIDLINE_LANDMARKS
)


_SEPARATORS: Final[str] = "_-. \t"


_PLACEHOLDERS: Final[dict[str, dict[str, str]]] = {
    "left": {"{S}": "L", "{s}": "l", "{Side}": "Left", "{side}": "left"},
    "right": {"{S}": "R", "{s}": "r", "{Side}": "Right", "{side}": "right"},
}


# Candidate templates, best first. Joint centres come before surface markers because they
# are where the segments really pivot; surface markers over the joint axis follow.
SIDED_TEMPLATES: Final[dict[str, tuple[str, ...]]] = {
    "toe": (
        "{S}Toe@joint",  # Motive bone: origin of the toe bone, the metatarsal heads
        "{Side}ToeBase",  # CMU / Mixamo BVH
        "{Side}ToeBase_End",
        "{Side}Toe_End",
        "{S}TOE",  # Plug-in Gait
        "{s}_toe_study",  # OpenCap
        "{s}_toe",
        "{s}_5meta_study",
        "{s}_5meta",  # OpenCap lab set: 5th metatarsal head when the toe marker is missing
        "{S}FM2",  # Motive Biomech (57)
        "{S}FM1+{S}FM5",
        "{S}FM5",  # Qualisys, CAST / IOR: first, second and fifth metatarsal heads
        "{S}FM",
        "{S}SM",
        "{S}VM",
        "{S}MT2",  # Helen Hayes / Qualisys gait variants
        "{S}MT1+{S}MT5",
        "{S}MT5",
        "{S}ToeTip",  # Motive Baseline
        "{S}ToeOut+{S}ToeIn",
        "{S}ForefootOut+{S}ForefootIn",
        "{S}ToeOut",
        "{S}BigToe+{S}SmallToe",  # OpenPose
        "{S}BigToe",
        "{S}.Toe.Tip",  # OpenSim gait2392
    ),
    "heel": (
        "{S}HEE",
        "{s}_calc_study",
        "{s}_calc",
        "{S}FCC",
        "{S}CA",  # CAST / IOR calcaneus
        "{S}CAL",
        "{S}HEEL",
        "{S}Heel",
        "{S}HeelBack",
        "{S}.Heel",
    ),
    "ankle": (
        "{S}AJC",  # Plug-in Gait virtual joint centre
        "{S}Foot@joint",  # Motive bone: origin of the foot bone, the ankle
        "{Side}Foot",
        "{s}_ankle_study+{s}_mankle_study",
        "{s}_ankle_study",
        "{s}_ankle+{s}_mankle",
        "{s}_ankle",
        "{S}ANK+{S}MED",  # Plug-in Gait with medial malleolus markers
        "{S}ANK+{S}MMA",
        "{S}ANK",
        "{s}_ankle_lat+{s}_ankle_med",
        "{S}FAL+{S}TAM",
        "{S}FAL",
        "{S}LM+{S}MM",  # CAST / IOR lateral and medial malleoli
        "{S}LM",
        "{S}LMAL+{S}MMAL",
        "{S}LMAL",
        "{S}AnkleOut",
        "{S}Ankle",
        "{S}.Ankle.Lat",
    ),
    "knee": (
        "{S}KJC",
        "{S}Shin@joint",  # Motive bone: origin of the shank, the knee
        "{Side}Leg",
        "{s}_knee_study+{s}_mknee_study",
        "{s}_knee_study",
        "{s}_knee+{s}_mknee",
        "{s}_knee",
        "{S}KNE+{S}KNM",  # Plug-in Gait with medial knee markers
        "{S}KNE+{S}MKNE",
        "{S}KNE",
        "{s}_knee_lat+{s}_knee_med",
        "{S}FLE+{S}FME",
        "{S}FLE",
        "{S}LE+{S}ME",  # CAST / IOR lateral and medial femoral epicondyles
        "{S}LE",
        "{S}LFE+{S}MFE",
        "{S}LFE",
        "{S}KneeOut",
        "{S}Knee",
        "{S}.Knee.Lat",
    ),
    "hip": (
        "{S}HJC",
        "{S}HJC_study",
        "{S}Thigh@joint",  # Motive bone: origin of the thigh, the hip joint
        "{Side}UpLeg",
        "{s}_hip",
        "{S}Hip",  # OpenPose key point (and Motive 3 style joint names)
    ),
    "trochanter": ("{S}FTC", "{S}GTR", "{S}GT", "{S}TRO", "{S}Troch", "{S}.Trochanter"),
    "asis": (
        "{S}ASI",
        "{S}ASIS",
        "{s}.ASIS_study",
        "{S}IAS",
        "Waist{S}Front",
    ),
    "psis": (
        "{S}PSI",
        "{S}PSIS",
        "{s}.PSIS_study",
        "{S}IPS",
        "Waist{S}Back",
        # Helen Hayes and some Qualisys sets have one sacral marker: it is the mid-PSIS.
        "SACR",
        "SACRUM",
        "SAC",
    ),
    "shoulder": (
        "{S}SJC",
        "{S}UArm@joint",  # Motive bone: origin of the upper arm, the shoulder joint
        "{Side}Arm",
        "{s}_shoulder_study",
        "{S}HGT",
        "{S}SHO",
        "{S}CAJ",
        "{S}SAE",  # Qualisys: acromion
        "{S}AC",  # CAST / ISB acromion
        "{S}ACR",
        "{S}GH",
        "{S}ShoulderTop",
        "{S}Shoulder@marker",  # OpenPose; Motive's LShoulder bone is the clavicle
        "{s}_shoulder",
        "{S}.Shoulder",
    ),
    "elbow": (
        "{S}EJC",
        "{S}FArm@joint",  # Motive bone: origin of the forearm, the elbow
        "{Side}ForeArm",
        "{s}_lelbow_study+{s}_melbow_study",
        "{s}_lelbow_study",
        "{s}_lelbow+{s}_melbow",
        "{s}_lelbow",
        "{S}ELB+{S}MELB",
        "{S}ELB",
        "{s}_elbow_lat+{s}_elbow_med",  # OpenCap lab (Vicon) set
        "{s}_elbow_lat",
        "{S}HLE+{S}HME",
        "{S}HLE",
        "{S}LHE+{S}MHE",  # CAST / ISB humeral epicondyles
        "{S}LHE",
        "{S}EL+{S}EM",
        "{S}EL",
        "{S}ElbowOut",
        "{S}Elbow",
        "{S}.Elbow.Lat",
    ),
    "wrist": (
        "{S}WJC",
        "{S}Hand@joint",  # Motive bone: origin of the hand, the wrist
        "{Side}Hand",
        "{s}_lwrist_study+{s}_mwrist_study",
        "{s}_lwrist_study",
        "{s}_lwrist+{s}_mwrist",
        "{s}_lwrist",
        "{s}_wrist_radius+{s}_wrist_ulna",  # OpenCap lab (Vicon) set
        "{s}_wrist_radius",
        "{S}WRA+{S}WRB",
        "{S}WRA",
        "{S}WRB",
        "{S}USP+{S}RSP",
        "{S}RSP",
        "{S}US+{S}RS",  # CAST / ISB ulnar and radial styloids
        "{S}RS",
        "{S}WristOut+{S}WristIn",
        "{S}WristOut",
        "{S}Wrist",
        "{S}.Wrist.Lat",
    ),
}


MIDLINE_DEFAULTS: Final[dict[str, tuple[str, ...]]] = {
    "pelvis": ("Hip@joint", "Hips", "Pelvis", "midHip", "Hip@marker"),
    "lower_spine": ("Ab@joint", "Spine", "L5", "S1"),
    "t10": ("T10", "TV10", "T8", "TV8", "T12", "TV12"),
    "sternum": ("STRN", "SXS", "PX", "Sternum", "Chest"),
    "c7": ("C7", "CV7", "C7_study", "VC7", "BackTop"),
    "clavicle": ("CLAV", "SJN", "IJ", "IJ_study", "Clavicle"),
    "neck": ("Neck",),
    "head": ("LFHD+RFHD+LBHD+RBHD", "LFHD+RFHD", "Head", "HeadTop", "FHD", "Nose"),
}


def expand_template(template: str, side: str) -> str:
    for placeholder, value in _PLACEHOLDERS[side].items():
        template = template.replace(placeholder, value)
    return template


def normalize_name(name: str) -> str:
    """The form names are compared in: no subject prefix, lower case, no ``_ - .`` or spaces.

    ``"Skeleton:L_Knee"`` -> ``"lknee"``; ``"r.ASIS_study"`` -> ``"rasisstudy"``.
    """
    base = name.rsplit(":", 1)[-1]
    return "".join(ch for ch in base.lower() if ch not in _SEPARATORS)


def subject_prefix(name: str) -> str:
    return name.rsplit(":", 1)[0] if ":" in name else ""


def normalize_prefix(prefix: str) -> str:
    return "".join(ch for ch in prefix.lower() if ch not in _SEPARATORS + ":")
