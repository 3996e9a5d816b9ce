"""The paper end to end in one call: :func:`run_demo` (``talos-sts demo``).

Steps: retarget the bundled demonstration onto TALOS (or fall back to the builtin stand-up),
simulate once with no pull (the baseline), optimise the pull with SLSQP at m = 6, the genetic
algorithm at m = 6, SLSQP at m = 20 and CMA-ES at m = 6, then write the figures, renders, videos,
tables and the HTML report. Files in ``out_dir`` (names are an interface):

==========================  =================================================================
``index.html``              the report (:mod:`talos_sts.report.report`), links to the files below
``summary.json``            every number of the report, the baseline verdict, date, machine,
                            versions, the quick flag and the file list
``table.csv``               one row per run (J, its terms, peak pull, impulse, nfev, time, ...)
``fig3_convergence.png``    best J against evaluations and wall time, one line per run
``fig4_force_profiles.png`` the optimised pull per hand [N] over time, one line per run, and
                            the helper's capacity
``pull_components.png``     the best run's pull per hand in the world frame: forward, up [N]
``angles.png``              demonstration / target / tracked sagittal angles [deg]
``fig5_seated.png``         render: TALOS seated on the chair
``fig5_standing.png``       render: the last state of the best assisted stand-up
``filmstrip.png``           render: the best assisted stand-up, evenly spaced frames
``standup_assisted.mp4``    the best assisted stand-up; ``standup_unassisted.mp4``: no pull
``runs/<run>/``             each run's files (:func:`talos_sts.pipeline.runs.write_run`)
==========================  =================================================================

Where off-screen rendering is not possible the PNG renders and MP4s are left out and the report
says what to install. The "best" run is the one with the lowest J among those that stood up
(among all runs if none did).

Writing: the files above are the demo's own set (:data:`OWN_FILES`), written with
:class:`talos_sts.io.ResultSet`: built in a hidden staging folder inside ``out_dir`` and
committed at the end, so ``out_dir`` holds the earlier demo's files or this one's, never a mix,
and a run that crashes or is killed before the end leaves the earlier results in place and
readable. Files in ``out_dir`` that are not the demo's own are kept (the folder is never
emptied); the demo's own files that this run does not make (renders after ``--no-render``) are
removed with the commit. When the runs are interrupted (Ctrl-C) or one fails after at least one
run finished, the finished runs are still written, with figures, table, summary and report, and
``summary.json``'s ``"incomplete"`` says what is missing and why (renders are then skipped);
then the interruption (or the error) is raised again. Leftovers of older versions' whole-folder
swap (``.<name>.old``, ``.<name>.tmp-<pid>-XXXX`` siblings) are tidied.
"""

from __future__ import annotations

import csv
import dataclasses
import datetime as _dt
import io
import json
import logging
import math
import os
import platform
import re
import shutil
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from talos_sts import io as outputs
from talos_sts.errors import ConfigError, RenderError, TrajectoryError
from talos_sts.optimize import SOLVERS, Progress
from talos_sts.pipeline.runs import (
    RUN_FILES,
    RunOutcome,
    atomic_write_text,
    helper_dict,
    optimize_standup,
    robustness_dict,
    versions,
    write_run,
)
from talos_sts.problem.costs import total_cost
from talos_sts.problem.standup import StandUpConfig, StandUpProblem
from talos_sts.problem.trajectory import JointTrajectory, builtin_standup
from talos_sts.robot.sagittal import SAGITTAL_ANGLES, sagittal_from_talos_targets
from talos_sts.robot.scene import SceneConfig, TalosScene, build_scene
from talos_sts.robot.sim import Simulator
from talos_sts.robot.torques import saturated_dicts, summary_line
from talos_sts.robot.verdict import StandVerdict, judge

if TYPE_CHECKING:
    from talos_sts.motion.types import JointAngles

log = logging.getLogger(__name__)

#: The paper's wall times [s] (MATLAB on "a typical desktop pc with i7 processor"), at m = 6.
PAPER_FMINCON_S = 41.0
PAPER_GA_S = 4922.0
PAPER_M = 6

FILES: dict[str, str] = {
    "report": "index.html",
    "summary": "summary.json",
    "table": "table.csv",
    "fig3": "fig3_convergence.png",
    "fig4": "fig4_force_profiles.png",
    "pull_components": "pull_components.png",
    "angles": "angles.png",
    "fig5_seated": "fig5_seated.png",
    "fig5_standing": "fig5_standing.png",
    "filmstrip": "filmstrip.png",
    "video_assisted": "standup_assisted.mp4",
    "video_unassisted": "standup_unassisted.mp4",
}

#: The demo's own files in ``out_dir`` (patterns): replaced as one set, every other file kept.
OWN_FILES: tuple[str, ...] = (*FILES.values(), *(f"runs/*/{name}" for name in RUN_FILES))

TABLE_COLUMNS: tuple[str, ...] = (
    "run",
    "solver",
    "m",
    "J",
    "K1*f1_head",
    "K2*f2_foot_pitch",
    "K3*f3_torso_vel",
    "K4*f4_weights",
    "peak_force_left_N",
    "peak_force_right_N",
    "impulse_left_Ns",
    "impulse_right_Ns",
    "nfev",
    "wall_time_s",
    "paper_wall_time_s",
    "stood_up",
)

# Display names, from the solvers' registry (talos_sts.optimize.SOLVERS).
SOLVER_NAMES = {name: cls.title or name for name, cls in SOLVERS.items()}

ProgressFn = Callable[[str], None]


# -- budgets ----------------------------------------------------------------------------------


@dataclass(frozen=True)
class DemoRun:
    """One optimisation run of the demo.

    Attributes:
        name: folder name under ``runs/`` (``slsqp_m6``).
        solver: registry name (``slsqp``, ``ga``, ``cmaes``).
        m: number of RBFs.
        max_evals: budget of simulated stand-ups.
        options: the solver's options (see :mod:`talos_sts.optimize`).
    """

    name: str
    solver: str
    m: int
    max_evals: int
    options: Mapping[str, Any] = field(default_factory=dict)

    @property
    def label(self) -> str:
        return f"{SOLVER_NAMES.get(self.solver, self.solver)}, m = {self.m}"


@dataclass(frozen=True)
class DemoBudget:
    """How much work the demo does: solver budgets and render sizes.

    One evaluation (a 4-5 s simulated stand-up) takes about 0.1 s of one core, so on a 2-core
    machine (batches run in parallel) :meth:`full` runs about 5 minutes (measured: 400 s with
    other jobs sharing the 2 cores), :meth:`quick` about 30 s and :meth:`tiny` (for tests)
    about 10 s, renders included; the renders and videos of :meth:`full` take about 30 s.

    Attributes:
        runs: the optimisation runs, in order.
        video_fps: frames per second of the MP4s [1/s].
        video_size: (width, height) of the MP4s [px].
        pose_size: (width, height) of the seated / standing renders [px].
        filmstrip_frames: tiles of the filmstrip.
        filmstrip_tile: (width, height) of each filmstrip tile [px].
        shadows: draw shadows in renders (slower with software OpenGL).
        progress_every_s: at most one solver progress message per run this often [s].
        robustness: replay every run's best pull under the ten perturbations (tests that only
            check the files' bookkeeping switch it off: it is half of a tiny demo's time).
    """

    runs: tuple[DemoRun, ...]
    video_fps: float = 30.0
    video_size: tuple[int, int] = (640, 360)
    pose_size: tuple[int, int] = (640, 480)
    filmstrip_frames: int = 6
    filmstrip_tile: tuple[int, int] = (400, 360)  # wide: the pull arrows reach ahead of the hands
    shadows: bool = True
    progress_every_s: float = 2.0
    robustness: bool = True

    def __post_init__(self) -> None:
        names = [r.name for r in self.runs]
        if not names or len(set(names)) != len(names):
            raise ConfigError(f"the demo needs at least one run and unique run names; got {names}")
        if not (self.video_fps > 0 and self.progress_every_s >= 0):
            raise ConfigError("video_fps must be > 0 and progress_every_s >= 0")

    @classmethod
    def full(cls) -> DemoBudget:
        """SLSQP until it converges (capped at 400 / 420 evaluations), GA 2400, CMA-ES 600."""
        return cls(
            runs=(
                DemoRun("slsqp_m6", "slsqp", 6, 400, {"maxiter": 100}),
                DemoRun(
                    "ga_m6", "ga", 6, 2400, {"pop_size": 30, "max_gen": 79, "stall_generations": 25}
                ),
                DemoRun("slsqp_m20", "slsqp", 20, 420, {"maxiter": 100}),
                DemoRun("cmaes_m6", "cmaes", 6, 600, {"sigma0": 0.25}),
            )
        )

    @classmethod
    def quick(cls) -> DemoBudget:
        """About 60 evaluations per run, GA population 10, small videos without shadows."""
        return cls(
            runs=(
                DemoRun("slsqp_m6", "slsqp", 6, 56, {"maxiter": 100}),
                DemoRun("ga_m6", "ga", 6, 60, {"pop_size": 10, "max_gen": 5}),
                DemoRun("slsqp_m20", "slsqp", 20, 63, {"maxiter": 100}),
                DemoRun("cmaes_m6", "cmaes", 6, 60, {"sigma0": 0.25}),
            ),
            video_fps=15.0,
            video_size=(480, 272),
            pose_size=(480, 360),
            filmstrip_tile=(300, 270),
            shadows=False,
        )

    @classmethod
    def tiny(cls) -> DemoBudget:
        """The smallest budget that runs every step (for tests): 1-2 batches per solver."""
        return cls(
            runs=(
                DemoRun("slsqp_m6", "slsqp", 6, 14, {"maxiter": 100}),
                DemoRun("ga_m6", "ga", 6, 12, {"pop_size": 6, "max_gen": 1}),
                DemoRun("slsqp_m20", "slsqp", 20, 21, {"maxiter": 100}),
                DemoRun("cmaes_m6", "cmaes", 6, 10, {"popsize": 4}),
            ),
            video_fps=5.0,
            video_size=(320, 240),
            pose_size=(320, 240),
            filmstrip_frames=4,
            filmstrip_tile=(120, 180),
            shadows=False,
            progress_every_s=0.0,
        )


# -- the demonstration ------------------------------------------------------------------------


def load_demo_trajectory(scene: TalosScene) -> tuple[JointTrajectory, JointAngles | None, str]:
    """The bundled demonstration retargeted onto TALOS: (targets, human angles, note).

    Uses :func:`.retarget.demo_trajectory`; when that module cannot be imported, falls
    back to :func:`~talos_sts.problem.trajectory.builtin_standup` (human angles ``None``) and
    says so in the note. Only an ``ImportError`` falls back; any other error propagates.
    """
    try:
        from talos_sts.pipeline.retarget import demo_trajectory
    except ImportError as exc:
        log.warning("retargeting unavailable (%s); using the builtin stand-up", exc)
        note = (
            "the retargeting module could not be imported "
            f"({type(exc).__name__}: {exc}), so TALOS follows the builtin stand-up instead: a "
            "kinematic path through four key poses with minimum-jerk blends, not a human "
            "recording."
        )
        return builtin_standup(scene), None, note
    trajectory, human = demo_trajectory(scene)
    note = (
        "the bundled demonstration was generated by a model of a human sit-to-stand (marker "
        "trajectories written to a C3D file), not recorded from a person with motion capture as "
        "in the paper; its angles were retargeted onto TALOS's joints. Give a real recording "
        "with 'talos-sts optimize --motion FILE' to use one."
    )
    return trajectory, human, note


def talos_sagittal_angles(scene: TalosScene, joints: NDArray[np.float64]) -> dict[str, Any]:
    """TALOS's left-side joint angles mapped back to the six human sagittal angles [deg].

    ``joints`` (T, n_joints) [rad] in the scene's joint order (targets, or positions taken
    from ``qpos[:, scene.joint_qpos_adr]``). The inverse of
    :func:`talos_sts.robot.sagittal.talos_targets_from_sagittal`, with the feet flat.
    """

    named = {n: joints[:, i] for i, n in enumerate(scene.joint_names)}
    rad = sagittal_from_talos_targets(named, scene.standing_ankle_offset)
    return {n: np.degrees(rad[n]) for n in SAGITTAL_ANGLES}


def human_angles_at(
    human: JointAngles, trajectory: JointTrajectory, times: NDArray[np.float64]
) -> dict[str, Any]:
    """The human angles [deg] at the rollout's ``times`` [s].

    Retargeting may prepend a blend from TALOS's seated pose, so the human recording is aligned
    with the trajectory's end: human time = trajectory time - (trajectory end - human end).
    """
    offset = max(0.0, float(trajectory.time[-1] - human.time[-1]))
    t = np.asarray(times, dtype=float) + float(trajectory.time[0]) - offset
    return {
        n: np.degrees(np.interp(t, human.time, np.asarray(getattr(human, n), dtype=float)))
        for n in SAGITTAL_ANGLES
    }


# -- helpers ----------------------------------------------------------------------------------


class _Forwarder:
    """An optimisation ``callback`` that forwards progress as text, at most every ``every_s``."""

    def __init__(self, progress: ProgressFn | None, label: str, every_s: float) -> None:
        self.progress = progress
        self.label = label
        self.every_s = every_s
        self._last = -math.inf

    def __call__(self, p: Progress) -> None:
        now = time.monotonic()
        if self.progress is None or now - self._last < self.every_s:
            return
        self._last = now
        self.progress(
            f"{self.label}: {p.stage}, {p.nfev} evaluations, best J {p.best_fun:.4g} "
            f"({p.elapsed_s:.1f} s)"
        )


def _cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.lower().startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine() or "unknown CPU"


def _verdict_dict(v: StandVerdict) -> dict[str, Any]:
    d = v.to_dict()
    return {
        k: (outputs.json_float(x) if isinstance(x, (float, np.floating)) else x)
        for k, x in d.items()
        if k != "reasons"
    } | {"reasons": list(v.reasons)}


def _run_summary(spec: DemoRun, outcome: RunOutcome) -> dict[str, Any]:
    r = outcome.result
    peak = outcome.peak_force()
    imp = outcome.impulse()
    usage = outcome.torque_usage()
    paper = {("slsqp", PAPER_M): PAPER_FMINCON_S, ("ga", PAPER_M): PAPER_GA_S}.get(
        (spec.solver, spec.m)
    )
    return {
        "name": spec.name,
        "label": spec.label,
        "solver": spec.solver,
        "solver_name": SOLVER_NAMES.get(spec.solver, spec.solver),
        "m": spec.m,
        "seed": r.seed,
        "max_evals": spec.max_evals,
        "options": dict(r.options),
        "fun": outputs.json_float(r.fun),
        "fun0": outputs.json_float(outcome.fun0),
        "terms": {k: outputs.json_float(v) for k, v in r.terms.items()},
        "weights_N": [outputs.json_float(v) for v in r.x],
        "peak_force_N": {"left": outputs.json_float(peak[0]), "right": outputs.json_float(peak[1])},
        "peak_time_s": outputs.json_float(outcome.peak_time()),
        "impulse_Ns": {"left": outputs.json_float(imp[0]), "right": outputs.json_float(imp[1])},
        "nfev": r.nfev,
        "nit": r.nit,
        "wall_time_s": outputs.json_float(r.wall_time_s),
        "success": r.success,
        "message": r.message,
        "stood": outcome.verdict.stood,
        "reasons": list(outcome.verdict.reasons),
        "verdict": _verdict_dict(outcome.verdict),
        "saturated_joints": saturated_dicts(usage),
        "torque_note": summary_line(usage),
        "robustness": robustness_dict(outcome.robustness),
        "helper": helper_dict(outcome),
        "paper_wall_time_s": paper,
        "dir": f"runs/{spec.name}",
    }


def _table_csv(runs: list[dict[str, Any]]) -> str:
    """``table.csv``: one row per run, numbers with 9 significant digits."""

    def num(v: Any) -> str:
        if v is None:
            return ""
        if isinstance(v, bool):
            return "yes" if v else "no"
        if isinstance(v, int):
            return str(v)
        return format(float(v), ".9g")

    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(TABLE_COLUMNS)
    for r in runs:
        terms = r["terms"]
        w.writerow(
            [
                r["name"],
                r["solver"],
                num(r["m"]),
                num(r["fun"]),
                *(num(terms.get(k)) for k in TABLE_COLUMNS[4:8]),
                num(r["peak_force_N"]["left"]),
                num(r["peak_force_N"]["right"]),
                num(r["impulse_Ns"]["left"]),
                num(r["impulse_Ns"]["right"]),
                num(r["nfev"]),
                num(r["wall_time_s"]),
                num(r["paper_wall_time_s"]),
                num(r["stood"]),
            ]
        )
    return buf.getvalue()


def _with_start(
    scene: TalosScene, qpos: NDArray[np.float64], t: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """A rollout's states with the seated start (t = 0) in front of them."""
    return np.vstack([scene.seated_qpos[None], qpos]), np.concatenate([[0.0], t])


#: Arrows of the pull in the renders: this many metres per newton (1 m for 100 N).
ARROW_M_PER_N = 1.0 / 100.0


def pull_arrows(scene: TalosScene, outcome: RunOutcome) -> NDArray[np.float64]:
    """The pull at each hand as arrows (T + 1, 2, 2, 3) = (start at the hand, vector [m]) for
    the states of :func:`_with_start` (no arrow at the seated start)."""
    sd = outcome.rollout.sensordata[0]
    hands = np.stack([scene.sensor(sd, f"hand_{s}_pos") for s in ("left", "right")], axis=1)
    arrows = np.stack([hands, outcome.force_world * ARROW_M_PER_N], axis=2)  # (T, 2, 2, 3)
    return np.concatenate([np.zeros((1, *arrows.shape[1:])), arrows])


# -- atomic output folder ---------------------------------------------------------------------


def _tmp_prefix(out_dir: Path) -> str:
    return f".{out_dir.name}.tmp-"


def _old_dir(out_dir: Path) -> Path:
    return out_dir.parent / f".{out_dir.name}.old"


def _tidy_siblings(out_dir: Path) -> None:
    """Undo a swap interrupted between its renames; remove temp folders of dead runs."""
    old = _old_dir(out_dir)
    if old.is_dir() and not out_dir.exists():
        log.warning("restoring %s from %s (an earlier swap was interrupted)", out_dir, old)
        os.rename(old, out_dir)
    pattern = re.compile(re.escape(_tmp_prefix(out_dir)) + r"(\d+)-")
    if not out_dir.parent.is_dir():
        return
    for p in out_dir.parent.iterdir():
        m = pattern.match(p.name)
        if m and p.is_dir() and not outputs.pid_alive(int(m.group(1))):
            log.info("removing %s, left by a run that was killed", p)
            shutil.rmtree(p, ignore_errors=True)


# -- the demo ---------------------------------------------------------------------------------


def run_demo(
    out_dir: Path,
    quick: bool = False,
    progress: ProgressFn | None = None,
    *,
    budget: DemoBudget | None = None,
    seed: int = 0,
    render: bool | None = None,
    scene_config: SceneConfig | None = None,
    problem_config: StandUpConfig | None = None,
) -> dict[str, Any]:
    """Run the whole demo and write its results to ``out_dir`` (replaced atomically).

    Args:
        out_dir: results folder (the CLI's default is ``results/demo``); created or replaced.
        quick: small budgets (:meth:`DemoBudget.quick`, about a minute) instead of the full
            ones (:meth:`DemoBudget.full`, about 5 minutes on 2 cores).
        progress: called with one line of text per stage and, at most every
            ``budget.progress_every_s`` seconds, with a solver's evaluations and best J. An
            exception it raises aborts the run: ``out_dir`` is left as it was, or, when it is
            raised in a later run, gets the finished runs marked incomplete (module docs).
        budget: overrides the budget chosen by ``quick`` (e.g. :meth:`DemoBudget.tiny`).
        seed: random seed of every run (GA, CMA-ES).
        render: ``False`` skips the renders and videos (the report says so); ``None`` renders
            when :func:`talos_sts.report.render.rendering_available` says it can.
        scene_config: the scene (default ``SceneConfig()``).
        problem_config: the problem of every run, its ``m`` replaced by each run's (default
            ``StandUpConfig()``).

    Returns:
        The summary (the content of ``summary.json``).
    """
    t_start = time.perf_counter()
    out_dir = Path(out_dir)
    b = budget or (DemoBudget.quick() if quick else DemoBudget.full())

    def say(msg: str) -> None:
        log.info("%s", msg)
        if progress is not None:
            progress(msg)

    outputs.check_output_dir(out_dir)
    if out_dir.name and out_dir.parent.is_dir():
        _tidy_siblings(out_dir)  # what the whole-folder swap of older versions left
    pending: list[BaseException] = []
    with outputs.ResultSet(out_dir, own=OWN_FILES) as rs:
        configs = (scene_config or SceneConfig(), problem_config or StandUpConfig())
        summary = _build(rs.staging, b, quick, seed, render, configs, say, t_start, pending)
    if pending:
        say(f"wrote the finished runs, marked incomplete: {out_dir / FILES['report']}")
        raise pending[0]
    say(f"done in {time.perf_counter() - t_start:.0f} s: {out_dir / FILES['report']}")
    return summary


def _build(
    out: Path,
    b: DemoBudget,
    quick: bool,
    seed: int,
    render: bool | None,
    configs: tuple[SceneConfig, StandUpConfig],
    say: ProgressFn,
    t_start: float,
    pending: list[BaseException] | None = None,
) -> dict[str, Any]:
    """Build every file in ``out``. When the runs stop early (Ctrl-C, an error) after one
    finished, the rest is built from the finished runs, the reason is put in ``pending`` (to be
    raised once the files are written) and ``summary["incomplete"]`` says what is missing."""
    from talos_sts.report.plots import (
        plot_angles,
        plot_convergence,
        plot_force_profiles,
        plot_pull_components,
    )

    pending = [] if pending is None else pending
    incomplete: list[str] = []

    scene_config, problem_config = configs
    say("building the TALOS scene")
    scene = build_scene(scene_config)
    say("retargeting the demonstration")
    trajectory, human, note = load_demo_trajectory(scene)

    sim = Simulator(scene)  # one thread pool for every problem
    problems: dict[int, StandUpProblem] = {}

    def problem_for(m: int) -> StandUpProblem:
        if m not in problems:
            cfg = dataclasses.replace(problem_config, m=m)
            problems[m] = StandUpProblem(scene, trajectory, cfg, sim=sim)
        return problems[m]

    try:
        say("baseline: following the demonstration with no pull")
        p0 = problem_for(b.runs[0].m)
        zero = np.zeros((1, p0.dim))
        base_roll = p0.simulate(zero)
        base_verdict = judge(scene, base_roll, p0.sim)[0]
        base_fun, base_terms = total_cost(p0.terms_of(zero, base_roll), p0.config.k)
        names = p0.config.k.labels()
        baseline = {
            "stood": base_verdict.stood,
            "reasons": list(base_verdict.reasons),
            "fun": outputs.json_float(base_fun[0]),
            "terms": {n: outputs.json_float(v) for n, v in zip(names, base_terms[0], strict=True)},
            "verdict": _verdict_dict(base_verdict),
        }
        say(
            "baseline: "
            + ("stood up" if base_verdict.stood else "did not stand up: ")
            + "; ".join(base_verdict.reasons)
        )

        outcomes: dict[str, RunOutcome] = {}
        run_rows: list[dict[str, Any]] = []
        for k, spec in enumerate(b.runs, 1):
            try:
                say(f"run {k}/{len(b.runs)}: {spec.label}, up to {spec.max_evals} evaluations")
                outcome = optimize_standup(
                    scene,
                    trajectory,
                    problem_for(spec.m).config,
                    spec.solver,
                    seed=seed,
                    max_evals=spec.max_evals,
                    options=dict(spec.options),
                    callback=_Forwarder(say, spec.label, b.progress_every_s),
                    problem=problem_for(spec.m),
                    robustness=b.robustness,
                )
                write_run(outcome, out / "runs" / spec.name)
            except (KeyboardInterrupt, Exception) as exc:
                if not outcomes:
                    raise  # nothing finished: the earlier results stay as they were
                pending.append(exc)
                why = "interrupted (Ctrl-C)" if isinstance(exc, KeyboardInterrupt) else repr(exc)
                incomplete += [
                    f"{r.name}: not run, the demo stopped: {why}" for r in b.runs[k - 1 :]
                ]
                break
            outcomes[spec.name] = outcome
            row = _run_summary(spec, outcome)
            run_rows.append(row)
            say(
                f"run {k}/{len(b.runs)}: {spec.label}: J {outcome.result.fun:.4g} after "
                f"{outcome.result.nfev} evaluations in {outcome.result.wall_time_s:.1f} s, "
                + ("stood up" if outcome.verdict.stood else "did not stand up")
            )
            if outcome.interrupted or outcome.error is not None:
                pending.append(outcome.error or KeyboardInterrupt())
                incomplete += [f"{spec.name}: {note}" for note in outcome.incomplete]
                incomplete += [f"{r.name}: not run, the demo was stopped" for r in b.runs[k:]]
                break
        if pending:
            render = False
            incomplete.append("renders and videos: skipped, the demo was stopped")

        stood = [r for r in run_rows if r["stood"]] or run_rows
        best = min(stood, key=lambda r: math.inf if r["fun"] is None else r["fun"])
        best_out = outcomes[best["name"]]

        say("figures: convergence, force profiles, joint angles")
        files: dict[str, str] = {}
        plot_convergence(
            {r["label"]: outcomes[r["name"]].result for r in run_rows}, out / FILES["fig3"]
        )
        files["fig3"] = FILES["fig3"]
        plot_force_profiles(
            {
                r["label"]: (outcomes[r["name"]].problem.time, outcomes[r["name"]].force[:, 0])
                for r in run_rows
            },
            out / FILES["fig4"],
            capacity_N=scene.config.helper.capacity_per_hand_N,
        )
        files["fig4"] = FILES["fig4"]
        plot_pull_components(
            best_out.problem.time,
            best_out.force_world,
            out / FILES["pull_components"],
            capacity_N=scene.config.helper.capacity_per_hand_N,
            title=f"({best['label']})",
        )
        files["pull_components"] = FILES["pull_components"]
        t = best_out.rollout.time
        series: dict[str, Mapping[str, Any]] = {}
        if human is not None:
            series["human demonstration"] = human_angles_at(human, trajectory, t)
        series["TALOS target"] = talos_sagittal_angles(scene, best_out.problem.targets)
        series[f"TALOS tracked ({best['label']})"] = talos_sagittal_angles(
            scene, best_out.rollout.qpos[0][:, scene.joint_qpos_adr]
        )
        plot_angles(t, series, out / FILES["angles"])
        files["angles"] = FILES["angles"]

        rendering = _renders(scene, b, render, best_out, base_roll.qpos[0], t, out, files, say)
        if pending:
            rendering["message"] = "rendering was skipped: the demo was stopped before the end."
    finally:
        sim.close()

    summary: dict[str, Any] = {
        "title": "TALOS sit-to-stand: the optimised pull on its hands",
        "date": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
        "quick": bool(quick),
        "seed": seed,
        "machine": {
            "cpu_count": os.cpu_count() or 1,
            "cpu_model": _cpu_model(),
            "platform": platform.platform(),
        },
        "versions": versions(),
        "demonstration": {
            "source": trajectory.source,
            "synthetic": True,  # the bundled demonstration and the builtin path both are
            "human_angles": human is not None,
            "note": note,
            "duration_s": trajectory.duration,
        },
        "problem": {
            "timestep_s": float(scene.model.opt.timestep),
            "motion_s": best_out.problem.motion_s,
            "settle_s": best_out.problem.config.settle_s,
            "upper_N": best_out.problem.config.upper,
            "scene_config": dataclasses.asdict(scene_config),
            "problem_config": dataclasses.asdict(problem_config),
        },
        "baseline": baseline,
        "runs": run_rows,
        "best_run": best["name"],
        "best_run_label": best["label"],
        "paper": {
            "fmincon_wall_time_s": PAPER_FMINCON_S,
            "ga_wall_time_s": PAPER_GA_S,
            "m": PAPER_M,
            "machine": "a typical desktop PC with an Intel Core i7 processor",
        },
        "rendering": rendering,
        "files": {**files, "report": FILES["report"], "summary": FILES["summary"]},
        "total_wall_time_s": time.perf_counter() - t_start,
        "incomplete": incomplete,
    }
    summary["files"]["table"] = FILES["table"]
    say("writing table.csv, summary.json and index.html")
    atomic_write_text(out / FILES["table"], _table_csv(run_rows))
    text = outputs.dumps_json(summary)
    atomic_write_text(out / FILES["summary"], text)
    summary = json.loads(text)  # exactly what summary.json holds (tuples as lists, ...)
    from talos_sts.report.report import write_report

    write_report(out, summary)
    return summary


def _renders(
    scene: TalosScene,
    b: DemoBudget,
    render: bool | None,
    best: RunOutcome,
    unassisted_qpos: NDArray[np.float64],
    t: NDArray[np.float64],
    out: Path,
    files: dict[str, str],
    say: ProgressFn,
) -> dict[str, Any]:
    """Write the PNG renders and MP4s into ``files``; returns the summary's ``rendering``."""
    if render is False:
        msg = "rendering was switched off by the caller (render=False)."
        return {"available": False, "message": msg, "errors": []}
    from talos_sts.report import render as rd

    ok, msg = rd.rendering_available()
    info: dict[str, Any] = {
        "available": ok,
        "message": msg,
        "errors": [],
        "arrow_N_per_m": 1.0 / ARROW_M_PER_N,
    }
    if not ok:
        say(f"renders skipped: {msg}")
        return info
    cam = rd.DEFAULT_CAMERA
    assisted_q, assisted_t = _with_start(scene, best.rollout.qpos[0], t)
    unassisted_q, _ = _with_start(scene, unassisted_qpos, t)

    def video(qpos: NDArray[np.float64], path: Path) -> object:
        return rd.write_mp4(
            scene.model,
            qpos,
            assisted_t,
            path,
            fps=b.video_fps,
            width=b.video_size[0],
            height=b.video_size[1],
            camera=cam,
            shadows=b.shadows,
        )

    jobs: list[tuple[str, str, Callable[[Path], object]]] = [
        (
            "fig5_seated",
            "render: seated",
            lambda p: rd.render_pose_png(
                scene.model, scene.seated_qpos, p, *b.pose_size, camera=cam, shadows=b.shadows
            ),
        ),
        (
            "fig5_standing",
            "render: standing at the end of the assisted motion",
            lambda p: rd.render_pose_png(
                scene.model, assisted_q[-1], p, *b.pose_size, camera=cam, shadows=b.shadows
            ),
        ),
        (
            "filmstrip",
            "render: filmstrip",
            lambda p: rd.render_filmstrip(
                scene.model,
                assisted_q,
                p,
                n_frames=b.filmstrip_frames,
                width=b.filmstrip_tile[0],
                height=b.filmstrip_tile[1],
                times=assisted_t,
                camera=cam,
                shadows=b.shadows,
                arrows=pull_arrows(scene, best),
            ),
        ),
        ("video_assisted", "video: assisted stand-up", lambda p: video(assisted_q, p)),
        ("video_unassisted", "video: no pull", lambda p: video(unassisted_q, p)),
    ]
    for key, what, job in jobs:
        say(what)
        try:
            job(out / FILES[key])
        except (RenderError, TrajectoryError) as exc:  # TrajectoryError: non-finite states
            log.warning("%s failed: %s", what, exc)
            info["errors"].append(f"{FILES[key]}: {exc}")
        else:
            files[key] = FILES[key]
    return info
