"""The benchmark script runs (smoke mode) and writes the keys users' tools read; no timing is
asserted here: speed targets are the benchmark's to check, on a quiet machine."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow

REQUIRED = (
    "ceiling_steps_per_s",
    "eval_steps_per_s_batch64",
    "ratio_to_ceiling",
    "naive_steps_per_s",
    "speedup_vs_naive",
    "slsqp_m6_wall_s",
    "slsqp_m6_fun",
    "ga_3000_wall_s",
    "ga_3000_fun",
    "ga_3000_steps_full",
    "ga_3000_steps_simulated",
    "ga_3000_best_J_full",
    "ga_3000_best_J_early_stop",
    "ga_3000_wall_s_full",
    "ga_3000_wall_s_early_stop",
    "ga_3000_steps_simulated_cost_bound",
    "ga_3000_best_J_cost_bound",
    "ga_3000_wall_s_cost_bound",
    "ga_3000_steps_simulated_fall_cost_bound",
    "ga_3000_best_J_fall_cost_bound",
    "cpu_count",
)


def test_bench_quick_writes_bench_json_with_every_required_key(tmp_path: Path) -> None:
    script = Path(__file__).resolve().parent.parent / "benchmarks" / "bench.py"
    proc = subprocess.run(
        [sys.executable, str(script), "--quick", "--no-scaling", "--out", str(tmp_path)],
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    report = json.loads((tmp_path / "bench.json").read_text())
    assert report["quick"] is True
    missing = [k for k in REQUIRED if k not in report]
    assert not missing, missing
    assert all(report[k] > 0 for k in REQUIRED)
    assert report["ga_3000_steps_simulated"] <= report["ga_3000_steps_full"]
    # the exact cost bound: the full GA's best, whatever it saved
    assert report["ga_3000_same_best_cost_bound"] is True
    assert report["ga_3000_best_J_ratio_cost_bound"] == 1.0
    assert set(report["targets"]) >= {"ratio_to_ceiling", "speedup_vs_naive"}
    assert "ratio_to_ceiling" in proc.stdout  # the printed table
