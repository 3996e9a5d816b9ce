"""``talos-sts sweep``: one optimisation per cell of a grid of settings, as Ray tasks.

A cell is one combination of the ``--grid SECTION.FIELD=V1,V2,...`` values (their product)
and one seed. Each cell is one Ray core task holding ``cpus_per_task`` CPUs; it runs
:func:`.runs.run_optimization`, the very pipeline of ``talos-sts optimize``, with as
many rollout threads as CPUs it holds, and writes the cell's run folder ``runs/<key>/`` (the
files ``optimize`` writes, plus ``cell.json``). ``key`` is a hash of the cell's full settings
(scene, problem and solver options with defaults filled in, solver, seed, budget, motion), so
running the same command again reuses every finished cell instead of recomputing it.

Files in the sweep folder: ``sweep.csv`` (one row per cell, rewritten atomically after each
cell), ``sweep.json`` (the engine, Ray's version, address, nodes and CPUs, the command's
settings, counts), ``sweep.png`` (peak pull against seat height, or the first grid field) and
``index.html`` linking them and every run.

A task that raises, or whose worker dies, is retried once (``max_retries=1``,
``retry_exceptions=True``); if it fails again the cell is recorded as failed with its error and
the other cells go on. Ctrl-C cancels the running cells and keeps every finished one.
"""

from __future__ import annotations

import argparse
import copy
import csv
import dataclasses
import hashlib
import html
import io
import itertools
import json
import logging
import os
import shutil
import socket
import sys
import tempfile
import time
import uuid
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

from talos_sts.config import load_sections, parse_value
from talos_sts.errors import ConfigError
from talos_sts.problem.standup import StandUpConfig
from talos_sts.robot.scene import SceneConfig

log = logging.getLogger(__name__)

SEAT_FIELD = "scene.seat_height"
RESULT_COLUMNS = (
    "seed",
    "solver",
    "status",
    "J",
    "nfev",
    "stood",
    "robust_stood",
    "robust_replays",
    "peak_left_N",
    "peak_right_N",
    "impulse_left_Ns",
    "impulse_right_Ns",
    "over_capacity",
    "wall_time_s",
    "cpu_time_s",
    "run_dir",
    "reused",
    "error",
    "key",
)


# -- the plan: grid, cells, validation (no Ray needed) ---------------------------------------


def split_values(raw: str) -> list[str]:
    """``"0.3,0.4"`` -> ``["0.3", "0.4"]``; commas inside ``[...]``, ``{...}`` or quotes stay,
    so ``"[0.9, 1.0],[1.0]"`` is two values."""
    out: list[str] = []
    buf: list[str] = []
    depth, quote = 0, ""
    for ch in raw:
        if quote:
            quote = "" if ch == quote else quote
        elif ch in "\"'":
            quote = ch
        elif ch in "[{":
            depth += 1
        elif ch in "]}":
            depth -= 1
        elif ch == "," and depth == 0:
            out.append("".join(buf).strip())
            buf = []
            continue
        buf.append(ch)
    out.append("".join(buf).strip())
    return out


def parse_grid(items: Sequence[str], sections: Sequence[str]) -> dict[str, list[str]]:
    """``["scene.seat_height=0.32,0.40"]`` -> ``{"scene.seat_height": ["0.32", "0.40"]}``
    (raw values; their fields and types are checked when the cells are built)."""
    grid: dict[str, list[str]] = {}
    for item in items:
        key, sep, raw = item.partition("=")
        key = key.strip()
        parts = key.split(".")
        if not sep or len(parts) < 2 or parts[0] not in sections or not all(parts):
            raise ConfigError(
                f"bad --grid {item!r}; write SECTION.FIELD=V1,V2,... with SECTION one of "
                f"{', '.join(sections)} (e.g. scene.seat_height=0.32,0.36,0.40)"
            )
        values = split_values(raw)
        if not raw.strip() or any(v == "" for v in values):
            raise ConfigError(
                f"--grid {key} has an empty value list or an empty value ({raw!r}); "
                "give one or more comma-separated values, e.g. scene.seat_height=0.32,0.40"
            )
        if key in grid:
            raise ConfigError(f"--grid {key} is given twice; list all its values in one --grid")
        if len(set(values)) != len(values):
            raise ConfigError(f"--grid {key} repeats a value ({raw!r})")
        grid[key] = values
    return grid


def parse_seeds(raw: str) -> list[int]:
    """``"0,1,2"`` -> ``[0, 1, 2]``."""
    try:
        seeds = [int(s) for s in raw.split(",")]
    except ValueError:
        raise ConfigError(
            f"--seeds must be comma-separated integers >= 0, e.g. 0,1,2; got {raw!r}"
        ) from None
    if not seeds or min(seeds) < 0 or len(set(seeds)) != len(seeds):
        raise ConfigError(f"--seeds must be distinct integers >= 0, e.g. 0,1,2; got {raw!r}")
    return seeds


@dataclass(frozen=True)
class Cell:
    """One optimisation of the sweep: its grid values (as written), seed and full settings."""

    index: int
    values: dict[str, str]
    seed: int
    solver: str
    motion: str
    max_evals: int | None
    scene: SceneConfig
    problem: StandUpConfig
    options: dict[str, Any]  # the solver's options as given (the key uses them with defaults)
    key: str
    motion_file: bytes | None = None  # the motion file's content, for nodes that lack the file

    @property
    def run_dir(self) -> str:
        """The cell's run folder, relative to the sweep folder."""
        return f"runs/{self.key[:16]}"

    def label(self) -> str:
        return _label(self.values, self.seed)


def _label(values: dict[str, str], seed: int) -> str:
    return ", ".join([*(f"{k}={v}" for k, v in values.items()), f"seed {seed}"])


@dataclass
class SweepPlan:
    grid: dict[str, list[str]]
    seeds: list[int]
    cells: list[Cell]
    settings: dict[str, Any]  # the command's settings, for sweep.json


def _file_digest(spec: str) -> str | None:
    path = Path(spec)
    if spec in ("demo", "builtin") or not path.is_file():
        return None
    return hashlib.sha256(path.read_bytes()).hexdigest()


def cell_key(
    scene: SceneConfig,
    problem: StandUpConfig,
    solver: str,
    options: dict[str, Any],
    seed: int,
    motion: str,
    max_evals: int | None,
) -> str:
    """SHA-256 of everything that decides a cell's result (solver options with defaults)."""
    from talos_sts.optimize import get_solver

    payload = {
        "scene": dataclasses.asdict(scene),
        "problem": dataclasses.asdict(problem),
        "solver": solver,
        "solver_options": get_solver(solver)(options).options.to_dict(),
        "seed": seed,
        "max_evals": max_evals,
        "motion": motion,
        "motion_sha256": _file_digest(motion),
    }
    text = json.dumps(payload, sort_keys=True, default=repr)
    return hashlib.sha256(text.encode()).hexdigest()


def plan_sweep(args: argparse.Namespace) -> SweepPlan:
    """Every cell of the sweep, each one's settings parsed and checked exactly as
    ``talos-sts optimize`` checks them (``--config``, ``--set``, then the grid's values)."""
    from talos_sts.optimize import get_solver
    from talos_sts.pipeline.settings import SECTIONS, optimize_configs

    grid = parse_grid(args.grid, SECTIONS)
    seeds = parse_seeds(args.seeds)
    if args.max_evals is not None and args.max_evals < 1:
        raise ConfigError(f"--max-evals must be >= 1; got {args.max_evals}")
    if args.cpus_per_task < 1:
        raise ConfigError(f"--cpus-per-task must be >= 1; got {args.cpus_per_task}")
    if args.motion not in ("demo", "builtin") and not Path(args.motion).is_file():
        raise ConfigError(f"--motion {args.motion!r}: no such file (or use demo, builtin)")
    combos = list(itertools.product(*grid.values())) if grid else [()]
    is_file = args.motion not in ("demo", "builtin")
    motion_file = Path(args.motion).read_bytes() if is_file else None
    cells: list[Cell] = []
    for combo in combos:
        values = dict(zip(grid, combo, strict=True))
        cell_args = copy.copy(args)
        cell_args.overrides = [*args.overrides, *(f"{k}={v}" for k, v in values.items())]
        try:
            scene, problem, options = optimize_configs(cell_args)
            get_solver(args.solver)(options)  # unknown or ill-typed solver options
        except ConfigError as exc:
            where = ", ".join(f"{k}={v}" for k, v in values.items())
            raise ConfigError(f"{exc}{f' (grid cell {where})' if where else ''}") from None
        for seed in seeds:
            key = cell_key(scene, problem, args.solver, options, seed, args.motion, args.max_evals)
            twin = next((c for c in cells if c.key == key), None)
            if twin is not None:  # two tasks would write one run folder at once
                raise ConfigError(
                    f"grid cells {twin.label()} and {_label(values, seed)} have the same "
                    "settings; drop one of the values"
                )
            cells.append(
                Cell(
                    len(cells),
                    values,
                    seed,
                    args.solver,
                    args.motion,
                    args.max_evals,
                    scene,
                    problem,
                    options,
                    key,
                    motion_file,
                )
            )
    settings = {
        "grid": grid,
        "seeds": seeds,
        "solver": args.solver,
        "motion": args.motion,
        "rbf": args.rbf,
        "max_evals": args.max_evals,
        "cpus_per_task": args.cpus_per_task,
        "config_file": str(args.config) if args.config else None,
        "config_sections": load_sections(args.config) if args.config else {},
        "set": list(args.overrides),
    }
    return SweepPlan(grid, seeds, cells, settings)


# -- Ray: connecting, and the task ----------------------------------------------------------


def check_address(address: str | None, timeout_s: float = 5.0) -> None:
    """``auto`` or ``HOST:PORT``, and for the latter a TCP connection that opens: Ray itself
    waits a minute or more before it gives up on an unreachable head."""
    if address in (None, "auto", "local"):
        return
    host, sep, port = address.rpartition(":")
    if address.startswith("ray://"):
        host, sep, port = address[len("ray://") :].rpartition(":")
    if not sep or not host or not port.isdigit():
        raise ConfigError(
            f"--address must be auto or HOST:PORT (e.g. 10.0.0.5:6379); got {address!r}"
        )
    try:
        with socket.create_connection((host, int(port)), timeout=timeout_s):
            pass
    except OSError as exc:
        raise ConfigError(
            f"cannot reach the Ray head at {address} ({exc}); start it there with "
            "'ray start --head --port=PORT', or drop --address to run locally"
        ) from None


def resolve_address(address: str | None) -> str:
    """``--address``, else ``RAY_ADDRESS`` (as ``ray job submit`` sets it), else ``local``: a
    new local Ray, not whatever cluster a ``ray start`` left running on this machine (which
    plain ``ray.init()`` would join)."""
    return address or os.environ.get("RAY_ADDRESS") or "local"


def connect(address: str) -> bool:
    """Join the cluster at ``address`` (``auto``: the one ``ray start`` runs on this machine),
    or with ``local`` start a local Ray on every core; reuse an already initialised Ray.
    Returns whether this call started Ray (the caller then shuts it down)."""
    import ray

    check_address(address)
    if ray.is_initialized():
        return False
    try:
        ray.init(
            address=address,
            include_dashboard=False,
            log_to_driver=False,
            logging_level=logging.WARNING,
        )
    except (ConnectionError, RuntimeError, ValueError) as exc:
        raise ConfigError(f"cannot join the Ray cluster at {address}: {exc}") from None
    return True


def cluster_info(address: str) -> dict[str, Any]:
    import ray

    nodes = [
        {
            "host": n.get("NodeManagerHostname"),
            "address": n.get("NodeManagerAddress"),
            "cpus": n.get("Resources", {}).get("CPU", 0.0),
            "alive": n.get("Alive"),
        }
        for n in ray.nodes()
    ]
    return {
        "engine": "ray",
        "ray_version": ray.__version__,
        "address": address,
        "gcs_address": ray.get_runtime_context().gcs_address,
        "nodes": nodes,
        "cpus": ray.cluster_resources().get("CPU", 0.0),
    }


def _reused_info(out: Path, address: str) -> dict[str, Any]:
    """sweep.json's engine fields when every cell was reused and Ray was not started: the
    nodes and CPUs of the run that computed them, where its sweep.json says."""
    import ray

    try:
        before = json.loads((out / "sweep.json").read_text())
    except (OSError, ValueError):
        before = {}
    return {
        "engine": "ray",
        "ray_version": ray.__version__,
        "address": address,
        "ray_started": False,
        "nodes": before.get("nodes", []),
        "cpus": before.get("cpus"),
        "note": "every cell was reused, so Ray was not started; nodes and cpus are those of "
        "the earlier run",
    }


def _task_threads() -> int:
    import ray

    cpus = ray.get_runtime_context().get_assigned_resources().get("CPU", 1.0)
    return max(1, int(cpus))


def run_cell(cell: Cell, out_dir: str, token: str) -> dict[str, Any]:
    """The Ray task: one optimisation into the cell's run folder. Where the driver's folder is
    not visible (another node without shared storage), it runs in a temporary folder and
    returns the files for the driver to write."""
    from talos_sts.pipeline.runs import run_optimization
    from talos_sts.pipeline.settings import CHECKPOINT_FILE

    t0, cpu0 = time.monotonic(), time.process_time()
    target = Path(out_dir) / cell.run_dir
    token_file = target / ".driver-token"
    shared = token_file.is_file() and token_file.read_text() == token
    tmp = None if shared else Path(tempfile.mkdtemp(prefix="talos-sts-cell-"))
    folder = target if tmp is None else tmp
    nthread = _task_threads()
    motion, scratch = cell.motion, None
    if cell.motion_file is not None and not _same_file(Path(cell.motion), cell.motion_file):
        scratch = Path(tempfile.mkdtemp(prefix="talos-sts-motion-"))
        motion = str(scratch / Path(cell.motion).name)  # same name: the format is read from it
        Path(motion).write_bytes(cell.motion_file)
    try:
        outcome = run_optimization(
            folder,
            cell.scene,
            cell.problem,
            cell.solver,
            motion=motion,
            seed=cell.seed,
            max_evals=cell.max_evals,
            options=cell.options,
            resume=(folder / CHECKPOINT_FILE).is_file(),
            nthread=nthread,
        )
        outcome.problem.sim.close()
        meta = {
            "key": cell.key,
            "status": "done",
            "values": cell.values,
            "seed": cell.seed,
            "solver": cell.solver,
            "motion": cell.motion,
            "max_evals": cell.max_evals,
            "wall_time_s": time.monotonic() - t0,
            "cpu_time_s": time.process_time() - cpu0,  # this process, rollout threads included
            "rollout_threads": nthread,
            "host": socket.gethostname(),
            "pid": os.getpid(),
        }
        if tmp is None:
            _atomic_write(folder / "cell.json", json.dumps(meta, indent=2))
            return {"meta": meta, "files": None}
        files = {p.name: p.read_bytes() for p in tmp.iterdir() if p.is_file()}
        return {"meta": meta, "files": files}
    finally:
        for d in (tmp, scratch):
            if d is not None:
                shutil.rmtree(d, ignore_errors=True)


def _same_file(path: Path, content: bytes) -> bool:
    try:
        return path.read_bytes() == content
    except OSError:
        return False


# -- files ----------------------------------------------------------------------------------


def _atomic_write(path: Path, data: str | bytes) -> None:
    """Temporary file in the same folder, fsync, :func:`os.replace`, fsync of the folder: a
    reader (or a crash) sees the old or the new file, never half of one."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.")
    try:
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp's 0600 would hide the table from other users
        with os.fdopen(fd, "wb") as f:
            f.write(data.encode() if isinstance(data, str) else data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    try:
        dfd = os.open(path.parent, os.O_RDONLY)
    except OSError:  # pragma: no cover - platforms without directory fds
        return
    try:
        os.fsync(dfd)
    finally:
        os.close(dfd)


def finished_meta(out: Path, cell: Cell) -> dict[str, Any] | None:
    """The cell's ``cell.json`` if an earlier run finished it (same key), else None."""
    folder = out / cell.run_dir
    try:
        meta = json.loads((folder / "cell.json").read_text())
    except (OSError, ValueError):
        return None
    if meta.get("key") != cell.key or meta.get("status") != "done":
        return None
    return meta if (folder / "result.json").is_file() else None


def over_capacity(data: dict[str, Any]) -> bool | None:
    """Whether the pull exceeds what the helper can give: result.json's own verdict
    (``helper.over_capacity``), else the peak against ``problem.peak_force_limit``, else
    unknown (a result.json of an older talos-sts)."""
    value = (data.get("helper") or {}).get("over_capacity")
    if isinstance(value, bool):
        return value
    limit = (data.get("problem") or {}).get("peak_force_limit")
    peak = data.get("peak_force_N") or {}
    if limit is None or not peak:
        return None
    return bool(max(peak.values()) > float(limit) * (1 + 1e-6))


def result_row(out: Path, cell: Cell, meta: dict[str, Any], reused: bool) -> dict[str, Any]:
    data = json.loads((out / cell.run_dir / "result.json").read_text())
    peak, imp = data.get("peak_force_N", {}), data.get("impulse_Ns", {})
    rob = data.get("robustness", {})
    return {
        "status": "done",
        "J": data["result"]["fun"],
        "nfev": data["result"]["nfev"],
        "stood": data["verdict"]["stood"],
        "robust_stood": rob.get("stood"),
        "robust_replays": rob.get("replays"),
        "peak_left_N": peak.get("left"),
        "peak_right_N": peak.get("right"),
        "impulse_left_Ns": imp.get("left"),
        "impulse_right_Ns": imp.get("right"),
        "over_capacity": over_capacity(data),
        "wall_time_s": meta.get("wall_time_s"),
        "cpu_time_s": meta.get("cpu_time_s"),
        "reused": reused,
        "error": "",
    }


def blank_row(cell: Cell, status: str, error: str = "") -> dict[str, Any]:
    return {
        **cell.values,
        **{c: None for c in RESULT_COLUMNS},
        "seed": cell.seed,
        "solver": cell.solver,
        "status": status,
        "run_dir": cell.run_dir,
        "reused": False,
        "error": error,
        "key": cell.key,
    }


def csv_text(rows: list[dict[str, Any]], grid: dict[str, list[str]]) -> str:
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=[*grid, *RESULT_COLUMNS], lineterminator="\n")
    w.writeheader()
    for row in rows:
        w.writerow({k: _cell_text(v) for k, v in row.items()})
    return buf.getvalue()


def _cell_text(v: Any) -> str:
    if v is None:
        return ""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return f"{v:.6g}"
    return str(v)


def read_csv(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def plot_sweep(rows: list[dict[str, Any]], grid: dict[str, list[str]], path: Path) -> str:
    """Peak pull (the larger hand's) against seat height, or the first grid field; a line per
    combination of the other grid values and the seed; cells that did not stand: crosses.
    Returns the x field."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    xkey = SEAT_FIELD if SEAT_FIELD in grid else next(iter(grid), "seed")
    others = [k for k in grid if k != xkey]
    raw_x = grid.get(xkey, sorted({str(r["seed"]) for r in rows}, key=int))
    parsed = [parse_value(v) for v in raw_x]
    numeric = all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in parsed)
    xpos = {
        raw: (float(p) if numeric else i)
        for i, (raw, p) in enumerate(zip(raw_x, parsed, strict=True))
    }
    series: dict[str, list[tuple[float, float, bool]]] = {}
    for row in rows:
        if row.get("status") != "done" or row.get("peak_left_N") is None:
            continue
        x = xpos[str(row[xkey])]
        label = ", ".join(f"{k.split('.')[-1]}={row[k]}" for k in others)
        if xkey != "seed":
            label = f"{label}, seed {row['seed']}" if label else f"seed {row['seed']}"
        peak = max(float(row["peak_left_N"]), float(row["peak_right_N"]))
        series.setdefault(label, []).append((x, peak, bool(row["stood"])))
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    for label, pts in series.items():
        pts.sort()
        xs, ys = [p[0] for p in pts], [p[1] for p in pts]
        (line,) = ax.plot(xs, ys, "-", label=label)
        for x, y, stood in pts:
            marker = "o" if stood else "x"
            ax.plot(x, y, marker, color=line.get_color(), markersize=7 if stood else 9)
    ax.plot([], [], "ko", label="stood up")
    ax.plot([], [], "kx", label="did not stand up")
    if not numeric:
        ax.set_xticks(list(xpos.values()), list(xpos))
    ax.set_xlabel(f"{xkey}{' [m]' if xkey == SEAT_FIELD else ''}")
    ax.set_ylabel("peak pull per hand [N]")
    ax.set_title("Peak of the best pull found in each cell")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return xkey


def index_html(rows: list[dict[str, Any]], grid: dict[str, list[str]], info: dict[str, Any]) -> str:
    cols = [*grid, "seed", "status", "J", "stood", "peak_left_N", "peak_right_N", "wall_time_s"]
    head = "".join(f"<th>{html.escape(c)}</th>" for c in [*cols, "run", "error"])
    body = []
    for r in rows:
        tds = "".join(f"<td>{html.escape(_cell_text(r.get(c)))}</td>" for c in cols)
        run = html.escape(str(r["run_dir"]))
        link = f'<a href="{run}/result.json">result.json</a>' if r["status"] == "done" else ""
        body.append(f"<tr>{tds}<td>{link}</td><td>{html.escape(str(r['error'] or ''))}</td></tr>")
    counts = info.get("counts", {})
    return f"""<!doctype html>
<html><head><meta charset="utf-8"><title>talos-sts sweep</title>
<style>body{{font-family:sans-serif;margin:2em}}table{{border-collapse:collapse}}
td,th{{border:1px solid #ccc;padding:2px 6px;font-size:13px}}</style></head><body>
<h1>talos-sts sweep</h1>
<p>{counts.get("done", 0)} of {counts.get("cells", 0)} cells done ({counts.get("reused", 0)}
reused), {counts.get("failed", 0)} failed; Ray {html.escape(str(info.get("ray_version")))} at
{html.escape(str(info.get("address")))}, {info.get("cpus")} CPUs.</p>
<p><a href="sweep.csv">sweep.csv</a> &middot; <a href="sweep.json">sweep.json</a></p>
<img src="sweep.png" alt="peak pull against the swept setting">
<table><tr>{head}</tr>
{chr(10).join(body)}
</table></body></html>
"""


# -- the driver -----------------------------------------------------------------------------


@dataclass
class SweepOutcome:
    rows: list[dict[str, Any]]
    info: dict[str, Any] = field(default_factory=dict)

    def count(self, status: str) -> int:
        return sum(r["status"] == status for r in self.rows)


def _error_text(exc: BaseException) -> str:
    cause = getattr(exc, "cause", None)
    err = cause if isinstance(cause, BaseException) else exc
    first = str(err).strip().splitlines()
    return f"{type(err).__name__}: {first[0] if first else ''}"[:500]


def _duration(s: float) -> str:
    s = max(0.0, s)
    if s < 90:
        return f"{s:.0f} s"
    if s < 5400:
        return f"{s / 60:.0f} min"
    return f"{s / 3600:.1f} h"


class Progress:
    """Cells done of total and the time left, on one rewritten stderr line (a line per cell
    where stderr is not a terminal)."""

    def __init__(self, total: int, stream: IO[str] | None = None) -> None:
        self.total = total
        self.stream = stream or sys.stderr
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.t0 = time.monotonic()

    def update(self, outcome: SweepOutcome, computed: int, to_compute: int, note: str = "") -> None:
        done = sum(r["status"] in ("done", "failed") for r in outcome.rows)
        elapsed = time.monotonic() - self.t0
        left = to_compute - computed
        if left <= 0:
            eta = "none left"
        elif computed:
            eta = f"~{_duration(elapsed / computed * left)} left"
        else:
            eta = "time left: after the first cell"
        msg = (
            f"sweep: {done}/{self.total} cells ({outcome.count('failed')} failed), "
            f"{_duration(elapsed)} elapsed, {eta}"
        )
        if self.tty:
            print(f"\r  {msg}   ", end="", file=self.stream, flush=True)
        elif note:
            print(f"  {msg}: {note}", file=self.stream, flush=True)

    def close(self) -> None:
        if self.tty:
            print(file=self.stream, flush=True)


def run_sweep(
    plan: SweepPlan,
    out: Path,
    *,
    address: str | None = None,
    cpus_per_task: int = 1,
    command: Sequence[str] = (),
    stream: IO[str] | None = None,
    on_row: Callable[[dict[str, Any]], None] | None = None,
) -> SweepOutcome:
    """Run (or reuse) every cell of ``plan`` on Ray and write the sweep's files into ``out``."""
    import ray

    from talos_sts.pipeline.runs import versions

    address = resolve_address(address)
    outcome = SweepOutcome([blank_row(c, "pending") for c in plan.cells])
    todo: list[Cell] = []
    for cell in plan.cells:
        meta = finished_meta(out, cell)
        try:
            if meta is not None:
                outcome.rows[cell.index].update(result_row(out, cell, meta, reused=True))
                continue
        except (OSError, ValueError, KeyError, TypeError) as exc:
            log.warning("%s: unreadable result.json (%s); computing it again", cell.run_dir, exc)
        todo.append(cell)
    # Starting Ray takes 5-15 s; with every cell reused there is nothing to give it.
    started = connect(address) if todo or ray.is_initialized() else False
    try:
        if ray.is_initialized():
            info = cluster_info(address)
        else:
            check_address(address)
            info = _reused_info(out, address)
        outcome.info = info
        out.mkdir(parents=True, exist_ok=True)
        token = uuid.uuid4().hex
        for cell in todo:
            _atomic_write(out / cell.run_dir / ".driver-token", token)
        t_start = time.time()

        def write(final: bool = False, interrupted: bool = False) -> None:
            _atomic_write(out / "sweep.csv", csv_text(outcome.rows, plan.grid))
            info.update(
                command=list(command),
                config=plan.settings,
                cpus_per_task=cpus_per_task,
                versions=versions(),
                started=time.strftime("%Y-%m-%dT%H:%M:%S", time.localtime(t_start)),
                wall_time_s=time.time() - t_start,
                interrupted=interrupted,
                counts={
                    "cells": len(plan.cells),
                    "done": outcome.count("done"),
                    "reused": sum(bool(r["reused"]) for r in outcome.rows),
                    "failed": outcome.count("failed"),
                    "not_run": sum(
                        r["status"] in ("pending", "running", "not run") for r in outcome.rows
                    ),
                },
            )
            _atomic_write(out / "sweep.json", json.dumps(info, indent=2, default=str))
            if final:
                xkey = plot_sweep(outcome.rows, plan.grid, out / "sweep.png")
                info["plot_x"] = xkey
                _atomic_write(out / "sweep.json", json.dumps(info, indent=2, default=str))
                _atomic_write(out / "index.html", index_html(outcome.rows, plan.grid, info))

        write()
        task = ray.remote(run_cell).options(
            num_cpus=cpus_per_task, max_retries=1, retry_exceptions=True
        )
        refs = {task.remote(cell, str(out.resolve()), token): cell for cell in todo}
        for cell in todo:
            outcome.rows[cell.index]["status"] = "running"
        progress = Progress(len(plan.cells), stream)
        computed = 0
        progress.update(outcome, computed, len(todo))
        pending = list(refs)
        try:
            while pending:
                ready, pending = ray.wait(pending, num_returns=1, timeout=1.0)
                for ref in ready:
                    cell = refs[ref]
                    row = outcome.rows[cell.index]
                    try:
                        res = ray.get(ref)
                    except Exception as exc:  # RayTaskError, WorkerCrashedError, ...
                        row.update(status="failed", error=_error_text(exc))
                        _atomic_write(out / cell.run_dir / "error.txt", f"{exc}\n")
                    else:
                        folder = out / cell.run_dir
                        if res["files"] is not None:  # ran where this folder is not visible
                            for name, data in res["files"].items():
                                _atomic_write(folder / name, data)
                            _atomic_write(folder / "cell.json", json.dumps(res["meta"], indent=2))
                        try:
                            row.update(result_row(out, cell, res["meta"], reused=False))
                        except (OSError, ValueError, KeyError, TypeError) as exc:
                            row.update(status="failed", error=f"unreadable result.json: {exc}")
                    (out / cell.run_dir / ".driver-token").unlink(missing_ok=True)
                    computed += 1
                    write()
                    if on_row is not None:
                        on_row(row)
                    progress.update(outcome, computed, len(todo), note=cell.label())
                if not ready:
                    progress.update(outcome, computed, len(todo))
        except KeyboardInterrupt:
            progress.close()
            for ref in pending:
                ray.cancel(ref, force=True)
            for row in outcome.rows:
                if row["status"] in ("pending", "running"):
                    row.update(status="not run", error="interrupted (Ctrl-C)")
            write(final=True, interrupted=True)
            raise
        progress.close()
        write(final=True)
        return outcome
    finally:
        if started:
            ray.shutdown()


def summary_lines(outcome: SweepOutcome, out: Path) -> list[str]:
    rows = outcome.rows
    fresh = [r for r in rows if r["status"] == "done" and not r["reused"]]
    per_cell = ""
    if fresh:
        wall = sum(float(r["wall_time_s"]) for r in fresh) / len(fresh)
        cpu = sum(float(r["cpu_time_s"] or 0.0) for r in fresh) / len(fresh)
        per_cell = f"; per computed cell {wall:.1f} s wall, {cpu:.1f} s CPU"
    lines = [
        f"{outcome.count('done')} of {len(rows)} cells done "
        f"({sum(bool(r['reused']) for r in rows)} reused), {outcome.count('failed')} failed"
        + per_cell
    ]
    for r in rows:
        if r["status"] == "failed":
            lines.append(f"  failed: {r['run_dir']}: {r['error']}")
    best = [r for r in rows if r["status"] == "done" and r["J"] is not None]
    if best:
        b = min(best, key=lambda r: float(r["J"]))
        lines.append(f"  lowest J {float(b['J']):.4g} in {b['run_dir']}")
    lines.append(f"wrote {out}/sweep.csv, sweep.json, sweep.png, index.html")
    return lines
