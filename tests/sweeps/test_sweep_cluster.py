"""Sweeps on Dask (a LocalCluster, and a scheduler with two workers started separately as
`dask scheduler` / `dask worker` processes) give the same summary rows as in-process runs;
a sweep killed part-way resumes with the same command, reusing the finished points."""

import contextlib
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

from harness.sweeps import grid_points, parse_grid, run_sweep

ROOT = Path(__file__).resolve().parents[2]
LOOP = "strain_pi_ki55"
GRID = ["controller.Kp=250,350", "controller.Ki=40,70"]
STOP = 4.0


def _rows(summary: pd.DataFrame) -> pd.DataFrame:
    return summary.drop(columns=["wall_s"]).reset_index(drop=True)


@pytest.fixture(scope="module")
def in_process(ssp_dir, tmp_path_factory):
    points = grid_points(parse_grid(GRID))
    out = tmp_path_factory.mktemp("serial")
    return _rows(
        run_sweep(ssp_dir / f"{LOOP}.ssp", points, out, workers=0, stop=STOP, progress=False)
    )


def test_a_local_cluster_gives_the_rows_of_in_process_runs(ssp_dir, tmp_path, in_process):
    points = grid_points(parse_grid(GRID))
    summary = run_sweep(
        ssp_dir / f"{LOOP}.ssp", points, tmp_path, workers=2, stop=STOP, progress=False
    )
    pd.testing.assert_frame_equal(_rows(summary), in_process)


def _stop(process: subprocess.Popen) -> None:
    """End a process group this test started (the worker's nanny has a child)."""
    if process.poll() is None:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(process.pid, signal.SIGTERM)
        try:
            process.wait(timeout=20)
        except subprocess.TimeoutExpired:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(process.pid, signal.SIGKILL)
            process.wait(timeout=10)


def test_a_separately_started_scheduler_and_two_workers_give_the_same_rows(
    ssp_dir, tmp_path, in_process
):
    from distributed import Client

    command = [sys.executable, "-m", "dask"]  # the CLI of this interpreter's dask
    scheduler_file = tmp_path / "scheduler.json"
    started = []
    path = os.pathsep.join(filter(None, [str(ROOT), os.environ.get("PYTHONPATH")]))
    common = {  # the workers run the code under test, whatever copy is installed
        "cwd": tmp_path,
        "env": {**os.environ, "PYTHONPATH": path},
        "start_new_session": True,
        "stdout": subprocess.DEVNULL,
        "stderr": subprocess.DEVNULL,
    }
    try:
        started.append(
            subprocess.Popen(
                [
                    *command,
                    "scheduler",
                    "--host",
                    "127.0.0.1",
                    "--port",
                    "0",
                    "--no-dashboard",
                    "--scheduler-file",
                    str(scheduler_file),
                ],
                **common,
            )
        )
        deadline = time.monotonic() + 60
        while not scheduler_file.is_file() and time.monotonic() < deadline:
            assert started[0].poll() is None, "dask scheduler exited"
            time.sleep(0.2)
        address = json.loads(scheduler_file.read_text())["address"]
        for i in range(2):
            started.append(
                subprocess.Popen(
                    [
                        *command,
                        "worker",
                        address,
                        "--nthreads",
                        "1",
                        "--nworkers",
                        "1",
                        "--no-dashboard",
                        "--name",
                        f"w{i}",
                    ],
                    **common,
                )
            )
        with Client(address, timeout="30s") as client:
            client.wait_for_workers(2, timeout=90)
        points = grid_points(parse_grid(GRID))
        summary = run_sweep(
            ssp_dir / f"{LOOP}.ssp",
            points,
            tmp_path / "out",
            scheduler=address,
            stop=STOP,
            progress=False,
        )
    finally:
        for process in reversed(started):
            _stop(process)
    pd.testing.assert_frame_equal(_rows(summary), in_process)


def test_a_killed_sweep_resumes_with_the_same_command(ssp_dir, tmp_path):
    out = tmp_path / "sweep"
    command = [
        sys.executable,
        "-m",
        "harness.cli.main",
        "sweep",
        str(ssp_dir / f"{LOOP}.ssp"),
        "--grid",
        "controller.Ki=30,40,50,60,70,80,90,100",
        "--stop",
        "20",
        "--workers",
        "0",
        "--out",
        str(out),
        "--no-plot",
        "--no-progress",
    ]
    first = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and first.poll() is None:
            if len(list((out / "points").glob("*.json"))) >= 2:
                break
            time.sleep(0.05)
        assert first.poll() is None, "the sweep ended before it could be killed"
        first.kill()
        first.wait(timeout=10)
    finally:
        if first.poll() is None:
            first.kill()
    finished = {p.name: p.read_bytes() for p in (out / "points").glob("*.json")}
    assert 2 <= len(finished) < 8
    second = subprocess.run(command, capture_output=True, text=True, timeout=300)
    assert second.returncode == 0, second.stderr
    assert f"reusing {len(finished)} finished point(s) of 8" in second.stdout
    summary = pd.read_parquet(out / "summary.parquet")
    assert list(summary["point"]) == list(range(8))
    assert (summary["status"] == "ok").all()
    for name, data in finished.items():  # reused, not rerun
        assert (out / "points" / name).read_bytes() == data
