"""The robot and its world: the MuJoCo scene of TALOS on a chair, the helper's pull, the
simulator, and what is read from a rollout (the stand-up verdict, joint torques).

Owns: :mod:`.scene` (building the model, its sensors, poses), :mod:`.sim` (the only module that
steps MuJoCo), :mod:`.verdict`, :mod:`.torques`, :mod:`.sagittal` (the six sagittal angles to
TALOS joints), :mod:`.kinematics`, :mod:`.helper` (the person who pulls), :mod:`.balance` (the
robot's own balance correction) and :mod:`.early_stop` (ending a hopeless rollout early).

May import: :mod:`talos_sts.config`, :mod:`talos_sts.errors`, :mod:`talos_sts.io`; nothing
above it (no problem, optimiser, pipeline or report).
"""
