"""``talos-sts``: the command line. Every subcommand writes into an output folder.

    talos-sts model-info [--json] [--export-mjcf DIR]
    talos-sts simulate [--trajectory FILE|builtin] [--force-csv FILE] --out DIR
    talos-sts retarget FILE|demo [--format ...] [--markers MAP.toml] [--cycle N] --out DIR
    talos-sts optimize [--motion FILE|demo|builtin] --solver slsqp|ga|cmaes --rbf M
                       [--initial-force FORCE.csv] --out DIR
    talos-sts sweep --grid SECTION.FIELD=V1,V2 [--seeds 0,1] [--address HOST:PORT] --out DIR
    talos-sts demo [--out DIR] [--quick] [--seed N] [--no-render]

``--config FILE`` (TOML/JSON, sections ``scene``, ``problem`` and, for ``optimize``, ``solver``)
and ``--set SECTION.FIELD=VALUE`` override any configuration field, e.g.
``--set scene.seat_height=0.32`` or ``--set solver.pop_size=100``.

Exit codes: 0 success; 1 an unexpected error (one line on stderr, the full traceback in a crash
report in the system's temporary folder); 2 a usage, input or output-folder error (the message
says what to fix); 130 interrupted (Ctrl-C; what was computed is written first, marked
incomplete). The output folder is checked before any work, and results are written as one set
(:mod:`talos_sts.io`). Heavy modules (MuJoCo, numpy) are imported inside the commands, so a
Ctrl-C while they load is an ordinary interruption, not a traceback.
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from talos_sts import __version__
from talos_sts.config import (
    check_rollout_steps,
    from_dict,
    load_sections,
    merge,
    parse_overrides,
)
from talos_sts.errors import ConfigError, SolverError, TalosStsError

if TYPE_CHECKING:  # imported where used: they load MuJoCo (see the module docstring)
    from talos_sts.scene import SceneConfig, TalosScene
    from talos_sts.standup import StandUpConfig
    from talos_sts.trajectory import JointTrajectory

SECTIONS = ("scene", "problem", "solver")
#: The GA/CMA-ES checkpoint in OUT (data only); LEGACY_CHECKPOINT_FILE, a pickle, is never read.
CHECKPOINT_FILE = "checkpoint.npz"
LEGACY_CHECKPOINT_FILE = "checkpoint.pkl"

EPILOG = """examples:
  talos-sts model-info --json
  talos-sts simulate --trajectory builtin --out results/sim0
  talos-sts retarget demo --out results/retarget
  talos-sts optimize --motion demo --solver slsqp --rbf 6 --out results/slsqp6
  talos-sts optimize --solver ga --rbf 6 --seed 1 --max-evals 3000 --out results/ga6 --resume
  talos-sts demo --quick

exit codes:
  0    success
  1    unexpected error: one line on stderr and the path of the full crash report
       (a talos-sts-crash-*.txt file in the system's temporary folder)
  2    usage, input or output-folder error; the message says what to fix
  130  interrupted (Ctrl-C); results computed before it are written, marked incomplete

--out folders are checked before any work (not a file, writable), never emptied: only the
command's own files are replaced, as one set (the earlier set or the new one, never a mix).
"""

#: The files each command writes into ``--out`` (replaced as one set, other files kept).
SIMULATE_FILES = ("sensors.csv", "sensors.npz", "trajectory.csv", "verdict.json")
MJCF_FILES = ("talos_sts_scene.xml", "meshes/**/*")


def _common(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--config",
        type=Path,
        help="TOML/JSON file with [scene], [problem] (and for optimize [solver]) tables",
    )
    p.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="SECTION.FIELD=VALUE",
        help="override one config field, e.g. scene.seat_height=0.32, problem.k.head=2 or "
        "solver.pop_size=100 (solver options: SLSQPOptions, GAOptions, CMAESOptions)",
    )
    p.add_argument("-v", "--verbose", action="store_true", help="log details to stderr")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="talos-sts",
        description="Find the pull on TALOS's hands that helps it stand up from a chair "
        "(MuJoCo, the real TALOS URDF, a human sit-to-stand demonstration).",
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--version", action="version", version=f"talos-sts {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    p = sub.add_parser("model-info", help="the model's mass, joints, limits, head heights")
    p.add_argument("--json", action="store_true", help="print JSON instead of a table")
    p.add_argument("--export-mjcf", type=Path, metavar="DIR", help="write the scene as MJCF")
    _common(p)

    p = sub.add_parser("simulate", help="one rollout: sensors (CSV + NPZ) and the verdict (JSON)")
    p.add_argument(
        "--trajectory",
        default="builtin",
        help="joint-target CSV (time, then TALOS joint names [rad]), 'builtin' or 'demo'",
    )
    p.add_argument("--force-csv", type=Path, help="pull CSV: time, force_left, force_right [N]")
    p.add_argument(
        "--settle", type=float, default=1.0, help="seconds simulated after the motion, 0 to 10"
    )
    p.add_argument("--out", type=Path, required=True, help="output folder")
    _common(p)

    p = sub.add_parser("retarget", help="a human sit-to-stand recording -> TALOS joint targets")
    p.add_argument("file", help="motion file (Motive CSV, C3D, TRC, BVH, angles CSV) or 'demo'")
    p.add_argument(
        "--format",
        default="auto",
        choices=("auto", "motive-csv", "c3d", "trc", "bvh", "angles-csv"),
    )
    p.add_argument("--markers", type=Path, help="TOML marker-name map (see README)")
    p.add_argument("--cycle", type=int, default=0, help="which sit-to-stand cycle (0 = first)")
    p.add_argument("--out", type=Path, required=True, help="output folder")
    _common(p)

    p = sub.add_parser(
        "optimize",
        help="optimise the pull's RBF weights (SLSQP, GA or CMA-ES)",
        description="Optimise the RBF weights of the pull on TALOS's hands to minimise the "
        "paper's J, then judge the best pull: the stand-up verdict, each joint's torque against "
        "its URDF limit, and ten perturbed replays (strength, timing, friction, mass). Writes "
        "result.json, force_profile.csv, trajectory.csv, sensors.npz and convergence.png.",
        epilog="""examples:
  talos-sts optimize --solver slsqp --rbf 6 --out results/slsqp6
  talos-sts optimize --solver ga --max-evals 3000 --set solver.pop_size=100 --out results/ga
  talos-sts optimize --solver ga --set "problem.pull_scales=[0.9, 1.0, 1.1]" --out results/robust
  talos-sts optimize --solver cmaes --set problem.k.torque=10 --out results/torque_aware
  talos-sts optimize --solver slsqp --initial-force helper.csv --out results/from_helper""",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument(
        "--motion",
        default="demo",
        help="'demo' (bundled demonstration), 'builtin', a motion file or a talos_targets.csv",
    )
    p.add_argument("--solver", required=True, help="slsqp, ga or cmaes")
    p.add_argument(
        "--rbf",
        type=int,
        default=None,
        metavar="M",
        help="number of RBF kernels, 1 to 100 (default 6; or problem.m, not both)",
    )
    p.add_argument("--seed", type=int, default=0, help="random seed (GA, CMA-ES)")
    p.add_argument("--max-evals", type=int, default=None, help="evaluation budget")
    p.add_argument(
        "--initial-force",
        type=Path,
        metavar="FORCE.csv",
        help="start from the least-squares RBF fit of this pull (time, force_left, force_right "
        "[N], time 0 at the motion's start), e.g. a measured helper's",
    )
    p.add_argument("--peak-force", type=float, default=None, help="limit per hand [N]")
    p.add_argument("--require-stand", action="store_true", help="stand-up margin as a constraint")
    p.add_argument("--resume", action="store_true", help="continue from OUT/checkpoint.npz")
    p.add_argument("--out", type=Path, required=True, help="output folder")
    _common(p)

    p = sub.add_parser(
        "sweep",
        help="one optimisation per cell of a grid of settings, as Ray tasks (local or a cluster)",
        description="Run one optimisation (exactly as 'optimize') per cell of the product of "
        "the --grid values and the seeds, each cell a Ray task, locally on every core or on a "
        "Ray cluster (--address). Finished cells are reused when the same command runs again. "
        "Writes OUT/sweep.csv, sweep.json, sweep.png, index.html and OUT/runs/<key>/.",
        epilog="""examples:
  talos-sts sweep --grid scene.seat_height=0.32,0.36,0.40 --solver cmaes --out results/seats
  talos-sts sweep --grid scene.seat_height=0.32,0.40 --grid problem.k.head=1,2 --seeds 0,1 \\
      --solver ga --max-evals 2000 --out results/seat_head
  talos-sts sweep --address HEAD:6379 --grid solver.pop_size=20,50,100 --solver ga \\
      --out results/pop""",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument(
        "--grid",
        action="append",
        default=[],
        metavar="SECTION.FIELD=V1,V2,...",
        help="values of one config field (the fields of --set), repeatable; cells = product",
    )
    p.add_argument("--motion", default="demo", help="as for optimize: demo, builtin or a file")
    p.add_argument("--solver", required=True, help="slsqp, ga or cmaes")
    p.add_argument("--rbf", type=int, default=6, metavar="M", help="number of RBF kernels")
    p.add_argument("--max-evals", type=int, default=None, help="evaluation budget per cell")
    p.add_argument("--seeds", default="0", help="comma-separated seeds, e.g. 0,1,2 (default 0)")
    p.add_argument("--peak-force", type=float, default=None, help="limit per hand [N]")
    p.add_argument("--require-stand", action="store_true", help="stand-up margin as a constraint")
    p.add_argument(
        "--address",
        default=None,
        metavar="auto|HOST:PORT",
        help="join a running Ray cluster (auto: the one 'ray start' runs here); "
        "default: $RAY_ADDRESS if set, else a new local Ray on every core",
    )
    p.add_argument(
        "--cpus-per-task",
        type=int,
        default=1,
        metavar="N",
        help="CPUs each cell holds (its rollout threads); default 1",
    )
    p.add_argument("--out", type=Path, required=True, help="sweep folder")
    _common(p)

    p = sub.add_parser("demo", help="the paper end to end: retarget, optimise x4, figures, report")
    p.add_argument("--out", type=Path, default=Path("results/demo"), help="output folder")
    p.add_argument("--quick", action="store_true", help="small budgets (under 2 minutes)")
    p.add_argument("--seed", type=int, default=0, help="random seed of the GA and CMA-ES runs")
    p.add_argument("--no-render", action="store_true", help="skip the renders and videos (faster)")
    _common(p)
    return parser


def _configs(
    args: argparse.Namespace, solver_section: bool = False
) -> tuple[SceneConfig, dict[str, Any], dict[str, Any]]:
    """The scene config, the problem's fields and the solver's options, from the config file
    with the ``--set`` overrides merged in."""
    from talos_sts.scene import SceneConfig

    data: dict[str, Any] = {}
    if args.config:
        data = load_sections(args.config)
        unknown = set(data) - set(SECTIONS)
        if unknown:
            raise ConfigError(
                f"unknown config section(s) {', '.join(sorted(unknown))}; "
                f"choose {', '.join(SECTIONS)}"
            )
    data = merge(data, parse_overrides(args.overrides, SECTIONS))
    if data.get("solver") and not solver_section:
        raise ConfigError(
            f"talos-sts {args.command} runs no single solver: the [solver] section applies to "
            "'talos-sts optimize' only"
        )
    scene = from_dict(SceneConfig, data.get("scene", {}))
    return scene, dict(data.get("problem", {})), dict(data.get("solver", {}))


def _progress(stream: Any = sys.stderr) -> Any:
    last = [0.0]

    def cb(p: Any) -> None:
        now = time.monotonic()
        if now - last[0] > 0.5:
            last[0] = now
            print(
                f"\r  {p.solver}: {p.stage}, {p.nfev} evaluations, best J {p.best_fun:.4g}, "
                f"{p.elapsed_s:.1f} s   ",
                end="",
                file=stream,
                flush=True,
            )

    return cb


def load_motion_trajectory(spec: str, scene: TalosScene) -> JointTrajectory:
    """'builtin', 'demo', a TALOS joint-target CSV, or a human motion file -> targets.

    'demo' is :func:`talos_sts.retarget.demo_trajectory`, the loader the demo and the benchmark
    use too."""
    from talos_sts.trajectory import builtin_standup, read_trajectory_csv

    if spec == "builtin":
        return builtin_standup(scene)
    if spec == "demo":
        from talos_sts.retarget import demo_trajectory

        return demo_trajectory(scene)[0]
    path = Path(spec)
    if path.suffix.lower() == ".csv":
        header = path.read_text().split("\n", 1)[0] if path.exists() else ""
        if "leg_left_4_joint" in header:
            return read_trajectory_csv(path)
    from talos_sts.retarget import retarget_file

    return retarget_file(spec, scene).trajectory


def cmd_model_info(args: argparse.Namespace) -> int:
    from talos_sts import io
    from talos_sts.scene import build_scene, scene_summary

    if args.export_mjcf:
        io.check_output_dir(args.export_mjcf)
    scene_cfg, _, _ = _configs(args)
    scene = build_scene(scene_cfg)
    info: dict[str, Any] = scene_summary(scene)
    if args.export_mjcf:
        with io.defer_interrupts(), io.ResultSet(args.export_mjcf, own=MJCF_FILES) as rs:
            scene.export_mjcf(rs.staging)  # mesh paths are relative: the folder can move
        info["exported_mjcf"] = str(args.export_mjcf / "talos_sts_scene.xml")
    if args.json:
        print(json.dumps(info, indent=2))
        return 0
    print(
        f"{info['robot']} ({info['urdf_variant']}, example-robot-data "
        f"{info['example_robot_data_version']}, MuJoCo {info['mujoco_version']}, collision: "
        f"{info['collision']}; pull: {info['pull_direction']})"
    )
    print(
        f"  total mass {info['total_mass_kg']:.2f} kg, {info['nv_dof']} DoF "
        f"({info['n_actuated_joints']} actuated joints + free base), timestep "
        f"{info['timestep_s']} s"
    )
    print(
        f"  head height: seated {info['seated_head_height_m']:.3f} m, standing "
        f"{info['standing_head_height_m']:.3f} m; seat {info['seat_height_m']} m"
    )
    print(f"  {'joint':22s} {'range [rad]':>18s} {'torque [N m]':>13s} {'kp':>7s} {'kv':>6s}")
    for j in info["joints"]:
        lo, hi = j["range_rad"]
        print(
            f"  {j['name']:22s} {lo:8.3f} .. {hi:6.3f} {j['torque_limit_Nm']:13.2f} "
            f"{j['kp']:7.0f} {j['kv']:6.1f}"
        )
    print(f"  actuators: {len(info['actuators'])} (32 position servos + pull_left, pull_right)")
    if args.export_mjcf:
        print(f"  wrote {info['exported_mjcf']} (open with: python -m mujoco.viewer --mjcf=...)")
    return 0


def cmd_simulate(args: argparse.Namespace) -> int:
    import numpy as np

    from talos_sts import io
    from talos_sts.helper import summarize_pull
    from talos_sts.runs import pull_directions, save_rollout_npz
    from talos_sts.scene import build_scene
    from talos_sts.sim import Simulator
    from talos_sts.torques import saturated_dicts, summary_line, torque_usage
    from talos_sts.trajectory import ForceProfile, read_force_csv
    from talos_sts.verdict import judge

    io.check_output_dir(args.out)
    scene_cfg, _, _ = _configs(args)
    if not (math.isfinite(args.settle) and 0.0 <= args.settle <= 10.0):
        raise ConfigError(f"--settle must be >= 0 and <= 10 s; got {args.settle}")
    scene = build_scene(scene_cfg)
    traj = load_motion_trajectory(args.trajectory, scene)
    force = read_force_csv(args.force_csv) if args.force_csv else ForceProfile.zero()
    dt = scene.model.opt.timestep
    n = check_rollout_steps(traj.duration, args.settle, dt)
    times = np.arange(1, n + 1) * dt
    sim = Simulator(scene)
    force.check_applicable(times, scene.config.hand_force_max)
    result = sim.rollout(traj.targets_at(scene, times), force.at(times))
    verdict = judge(scene, result, sim)[0]
    usage = torque_usage(scene, result)
    pull = summarize_pull(
        times,
        force.at(times),
        pull_directions(scene, result),
        scene.config.helper.capacity_per_hand_N,
    )
    out: Path = args.out
    report = {
        **verdict.to_dict(),
        "joint_torques": [u.to_dict() for u in usage],
        "saturated_joints": saturated_dicts(usage),
        "helper": pull.to_dict(),
    }
    with io.defer_interrupts(), io.ResultSet(out, own=SIMULATE_FILES) as rs:
        save_rollout_npz(scene, result, rs.path("sensors.npz"), force=force.at(times))
        cols, names = [result.time[:, None]], ["time"]
        for name, s in scene.sensors.items():
            cols.append(scene.sensor(result.sensordata[0], name))
            names += [name] if s.dim == 1 else [f"{name}_{i}" for i in range(s.dim)]
        np.savetxt(
            rs.path("sensors.csv"),
            np.hstack(cols),
            delimiter=",",
            fmt="%.7g",
            header=",".join(names),
            comments="",
        )
        traj.to_csv(rs.path("trajectory.csv"))
        rs.write_json("verdict.json", report)
    print(
        f"{'stood up' if verdict.stood else 'did not stand up'}: "
        f"{'; '.join(verdict.reasons) or 'all criteria met'}"
    )
    print(pull.summary_line())
    print(summary_line(usage))
    print(f"wrote {out}/sensors.csv, sensors.npz, trajectory.csv, verdict.json")
    return 0


def cmd_retarget(args: argparse.Namespace) -> int:
    from talos_sts import io
    from talos_sts.retarget import retarget_file, write_retarget
    from talos_sts.scene import build_scene

    io.check_output_dir(args.out)
    scene_cfg, _, _ = _configs(args)
    scene = build_scene(scene_cfg)
    res = retarget_file(args.file, scene, fmt=args.format, markers=args.markers, cycle=args.cycle)
    files = write_retarget(res, scene, args.out)
    print(f"wrote {', '.join(str(f) for f in files)}")
    return 0


def optimize_configs(
    args: argparse.Namespace,
) -> tuple[SceneConfig, StandUpConfig, dict[str, Any]]:
    """The scene, problem and solver settings of an ``optimize`` (or ``sweep``) command line,
    every value checked before any scene is built."""
    from talos_sts.optimize import SOLVERS, get_solver
    from talos_sts.standup import StandUpConfig

    if args.solver not in SOLVERS:  # exact names here; get_solver also takes other cases
        raise ConfigError(f"unknown solver {args.solver!r}; choose {', '.join(SOLVERS)}")
    scene_cfg, problem_data, solver_options = _configs(args, solver_section=True)
    # A value given both as an option and as a problem field must agree (no silent precedence).
    for option, field, value in (
        ("--rbf", "m", args.rbf),
        ("--peak-force", "peak_force_limit", getattr(args, "peak_force", None)),
        ("--require-stand", "require_stand", True if getattr(args, "require_stand", 0) else None),
    ):
        if value is None:
            continue
        if field in problem_data and problem_data[field] != value:
            raise ConfigError(
                f"{option} {value} and problem.{field} = {problem_data[field]!r} (from --config "
                f"or --set) disagree; give one of them"
            )
        problem_data[field] = value
    problem_data.setdefault("m", 6)
    cfg = from_dict(StandUpConfig, problem_data)
    if getattr(args, "seed", 0) < 0:
        raise ConfigError(f"--seed must be an integer >= 0; got {args.seed}")
    if args.max_evals is not None and args.max_evals < 1:
        raise ConfigError(f"--max-evals must be an integer >= 1; got {args.max_evals}")
    get_solver(args.solver).Options.from_mapping(solver_options)
    return scene_cfg, cfg, solver_options


def cmd_optimize(args: argparse.Namespace) -> int:
    from talos_sts import io
    from talos_sts.robustness import summary_line as robustness_line
    from talos_sts.runs import run_optimization
    from talos_sts.torques import summary_line

    io.check_output_dir(args.out)
    legacy = args.out / LEGACY_CHECKPOINT_FILE
    if args.resume and legacy.exists() and not (args.out / CHECKPOINT_FILE).exists():
        raise SolverError(
            f"--resume: {legacy} is a checkpoint of an older talos-sts, a pickle, which can run "
            "code when loaded, so it is never read; this run is not resumable from it: use a new "
            "--out or drop --resume (and delete it)"
        )
    scene_cfg, cfg, solver_options = optimize_configs(args)
    out: Path = args.out
    outcome = run_optimization(
        out,
        scene_cfg,
        cfg,
        args.solver,
        motion=args.motion,
        seed=args.seed,
        max_evals=args.max_evals,
        options=solver_options,
        initial_force=args.initial_force,
        resume=args.resume,
        callback=_progress(),
        note=lambda msg: print(msg, file=sys.stderr),
    )
    r, v = outcome.result, outcome.verdict
    left, right = outcome.peak_force()
    print(
        f"{r.message}\nJ = {r.fun:.4g} (initial {outcome.fun0:.4g}), nfev {r.nfev}, "
        f"{r.wall_time_s:.1f} s; peak pull {left:.0f} / {right:.0f} N at "
        f"{outcome.peak_time():.2f} s; {'stood up' if v.stood else 'did not stand up'}"
        f"{'' if v.stood else ': ' + '; '.join(v.reasons)}"
    )
    print(outcome.pull_summary().summary_line())
    print(summary_line(outcome.torque_usage()))
    print(robustness_line(outcome.robustness) if outcome.robustness else "robustness: not checked")
    print(
        f"wrote {out}/result.json, force_profile.csv, trajectory.csv, sensors.npz, convergence.png"
    )
    for note in outcome.incomplete:
        print(f"incomplete: {note}", file=sys.stderr)
    if outcome.error is not None:
        raise outcome.error
    if outcome.interrupted:
        raise KeyboardInterrupt
    return 0


def cmd_sweep(args: argparse.Namespace) -> int:
    from talos_sts.sweep import plan_sweep, run_sweep, summary_lines

    plan = plan_sweep(args)  # every cell's settings checked before Ray starts
    print(
        f"sweep: {len(plan.cells)} cells ({len(plan.cells) // len(plan.seeds)} settings x "
        f"{len(plan.seeds)} seeds), {args.solver}, m = {plan.cells[0].problem.m}",
        file=sys.stderr,
    )
    outcome = run_sweep(
        plan,
        args.out,
        address=args.address,
        cpus_per_task=args.cpus_per_task,
        command=["talos-sts", *sys.argv[1:]],
    )
    print("\n".join(summary_lines(outcome, args.out)))
    return 0 if outcome.count("failed") == 0 else 1


def cmd_demo(args: argparse.Namespace) -> int:
    from talos_sts import io
    from talos_sts.demo import run_demo
    from talos_sts.standup import StandUpConfig

    io.check_output_dir(args.out)
    scene_cfg, problem_data, _ = _configs(args)
    if "m" in problem_data:
        raise ConfigError("demo runs m = 6 and m = 20 itself; drop problem.m (use optimize)")
    problem_cfg = from_dict(StandUpConfig, problem_data)

    def progress(msg: str) -> None:
        print(msg, file=sys.stderr, flush=True)

    summary = run_demo(
        args.out,
        quick=args.quick,
        progress=progress,
        seed=args.seed,
        render=False if args.no_render else None,
        scene_config=scene_cfg,
        problem_config=problem_cfg,
    )
    print(f"report: {args.out / 'index.html'}")
    runs = summary.get("runs", [])
    for run in runs if isinstance(runs, list) else []:
        print(
            f"  {run.get('label', run.get('solver'))}: J {run.get('fun', float('nan')):.4g}, "
            f"{run.get('wall_time_s', 0):.1f} s, stood up: {run.get('stood')}"
        )
    return 0


COMMANDS = {
    "model-info": cmd_model_info,
    "simulate": cmd_simulate,
    "retarget": cmd_retarget,
    "optimize": cmd_optimize,
    "sweep": cmd_sweep,
    "demo": cmd_demo,
}


def main(argv: Sequence[str] | None = None) -> int:
    """Run one command; returns the exit code (0, 1, 2 or 130: see ``--help``)."""
    words = list(sys.argv[1:] if argv is None else argv)
    command = words[0] if words and not words[0].startswith("-") else "?"
    try:
        parser = build_parser()
        args = parser.parse_args(words)
        command = args.command
        logging.basicConfig(
            level=logging.INFO if args.verbose else logging.WARNING,
            format="%(levelname)s %(name)s: %(message)s",
        )
        from talos_sts.io import route_mujoco_warnings

        route_mujoco_warnings()  # not MUJOCO_LOG.TXT in the current folder
        return COMMANDS[args.command](args)
    except TalosStsError as exc:
        print(f"talos-sts {command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"talos-sts {command}: interrupted", file=sys.stderr)
        return 130
    except OSError as exc:  # a file that cannot be read or written: the user can fix it
        where = f" {exc.filename}" if exc.filename else ""
        print(f"talos-sts {command}: error:{where}: {exc.strerror or exc}", file=sys.stderr)
        return 2
    except Exception as exc:
        from talos_sts.io import write_crash_report

        report = write_crash_report(exc, words)
        where = f"full report: {report}" if report else "no report could be written"
        print(
            f"talos-sts {command}: unexpected error: {type(exc).__name__}: {exc} ({where}; "
            "please include it when reporting the problem)",
            file=sys.stderr,
        )
        return 1


if __name__ == "__main__":
    sys.exit(main())
