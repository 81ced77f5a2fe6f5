"""``formation-env benchmark --backend ray``: cells as Ray tasks on a real local Ray instance
(``num_cpus=2``, started here, shut down after), checked against the local backend's CSVs."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

ray = pytest.importorskip("ray")

from formation_env import cli  # noqa: E402
from formation_env.experiments.benchmark import SweepPlan, parse_policies, parse_scenarios, run_sweep  # noqa: E402
from formation_env.experiments.benchmark.sweep import timed_cell  # noqa: E402
from formation_env.integrations.ray_sweep import ray_runner  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def local_ray():
    from formation_env.integrations.ray_session import start_ray, stop_ray

    start_ray(num_cpus=2)  # retries a start that times out on a busy machine
    yield
    stop_ray()


@pytest.fixture
def scenario(tmp_path) -> str:
    text = (ROOT / "configs" / "thesis" / "basic_4_lab.yaml").read_text()
    path = tmp_path / "short.yaml"
    path.write_text(text.replace("name: basic_4_lab", "name: short") + "\nworld: {max_time: 3.0}\n")
    return str(path)


def _plan(scenario: str, seeds=(0, 1)) -> SweepPlan:
    return SweepPlan(parse_policies("thesis,zero"), parse_scenarios(scenario), tuple(seeds))


def test_ray_cells_give_the_local_csv_and_mix_with_local_ones(local_ray, scenario, tmp_path):
    local = run_sweep(_plan(scenario), tmp_path / "local", jobs=1, progress=False, figures=False)
    on_ray = run_sweep(
        _plan(scenario, (0,)), tmp_path / "mixed", runner=ray_runner(), progress=False, figures=False
    )
    assert on_ray.ran == 2
    # resume on the other backend: seed 0's cells came from Ray, seed 1's run here
    mixed = run_sweep(_plan(scenario), tmp_path / "mixed", jobs=1, progress=False, figures=False)
    assert (mixed.ran, mixed.reused) == (2, 2)
    assert (tmp_path / "mixed" / "cells.csv").read_bytes() == (local.out / "cells.csv").read_bytes()
    everything = run_sweep(
        _plan(scenario), tmp_path / "ray", runner=ray_runner(), progress=False, figures=False
    )
    assert everything.ran == 4
    assert (tmp_path / "ray" / "cells.csv").read_bytes() == (local.out / "cells.csv").read_bytes()
    assert ray.is_initialized()  # a runner leaves an instance it did not start running


def test_a_killed_worker_loses_no_cell(local_ray, scenario, tmp_path):
    marks = tmp_path / "marks"
    marks.mkdir()

    def dies_once(cell):
        mark = Path(marks) / f"{cell.policy}-{cell.seed}"
        if not mark.exists():
            mark.write_text(str(os.getpid()))
            os._exit(1)  # the worker process dies mid-task, as if killed
        return timed_cell(cell)

    result = run_sweep(
        _plan(scenario),
        tmp_path / "ray",
        runner=ray_runner(cell_function=dies_once),
        progress=False,
        figures=False,
    )
    assert result.ran == 4 and len(list(marks.iterdir())) == 4  # every cell's first worker died
    local = run_sweep(_plan(scenario), tmp_path / "local", jobs=1, progress=False, figures=False)
    assert (tmp_path / "ray" / "cells.csv").read_bytes() == (local.out / "cells.csv").read_bytes()


def test_the_cli_runs_a_two_cell_sweep_on_ray(scenario, tmp_path, capsys):
    args = ["benchmark", "--quiet", "--policies", "thesis", "--scenarios", scenario, "--seeds", "0-1"]
    assert cli.main([*args, "--out", str(tmp_path / "ray"), "--backend", "ray", "--jobs", "2"]) == 0
    assert "2 cells (2 run, 0 reused)" in capsys.readouterr().out
    assert cli.main([*args, "--out", str(tmp_path / "local"), "--jobs", "1"]) == 0
    assert (tmp_path / "ray" / "cells.csv").read_bytes() == (tmp_path / "local" / "cells.csv").read_bytes()


def test_an_address_where_nothing_listens_is_one_line_and_exit_2(tmp_path):
    import socket

    with socket.socket() as s:  # a port that was free a moment ago
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    out = tmp_path / "out"
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "formation_env",
            "benchmark",
            "--policies",
            "thesis",
            "--scenarios",
            "thesis/basic_4",
            "--seeds",
            "0",
            "--out",
            str(out),
            "--backend",
            "ray",
            "--address",
            f"127.0.0.1:{port}",
        ],
        capture_output=True,
        text=True,
        timeout=600,  # a hang guard only: the probe answers in seconds, Ray's own retries take minutes
    )
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and f"127.0.0.1:{port}" in lines[0] and "ray start --head" in lines[0]
    assert not out.exists()
    assert (
        cli.main(
            [
                "benchmark",
                "--policies",
                "thesis",
                "--scenarios",
                "thesis/basic_4",
                "--out",
                str(out),
                "--address",
                "127.0.0.1:1",
            ]
        )
        == 2
    )  # --address without --backend ray


def test_resources_are_checked_before_anything_runs(tmp_path, capsys):
    from formation_env.integrations.ray_session import parse_resources

    assert parse_resources("worker_node=1, big = 2") == {"worker_node": 1.0, "big": 2.0}
    for text, message in [
        ("worker_node", "expected NAME=AMOUNT"),
        ("a=1,a=2", "a given twice"),
        ("a=0", "must be > 0"),
        ("a=1.5", "a fraction up to 1 or a whole number"),
        ("GPU=1", "GPU is Ray's own resource"),
    ]:
        with pytest.raises(ValueError, match=message):
            parse_resources(text)
    with pytest.raises(ValueError, match="--resources: a: the amount must be > 0"):
        ray_runner(resources={"a": -1})
    args = [
        "benchmark",
        "--policies",
        "thesis",
        "--scenarios",
        "thesis/basic_4",
        "--out",
        str(tmp_path / "out"),
    ]
    assert cli.main([*args, "--resources", "worker_node=1"]) == 2  # without --backend ray
    assert cli.main([*args, "--backend", "ray", "--resources", "worker_node"]) == 2
    err = capsys.readouterr().err
    assert "--resources: only with --backend ray" in err and "expected NAME=AMOUNT" in err
    assert not (tmp_path / "out").exists()
