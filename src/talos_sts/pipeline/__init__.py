"""What a command runs, end to end: retargeting a recording (:mod:`.retarget`, :mod:`.ik`,
:mod:`.feasibility`), one optimisation and its files (:mod:`.runs`, :mod:`.robustness`), a grid
of them on Ray (:mod:`.sweep`) and the paper's demonstration (:mod:`.demo`).

May import every other subpackage (robot, motion, problem, optimize, report) and config, errors
and io; only the command line (:mod:`talos_sts.cli`) imports it.
"""
