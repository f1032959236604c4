"""mjosc sweep: rows equal single runs, resume after SIGINT/SIGTERM gives the same table, bad input exits 2."""

from __future__ import annotations

import json
import math
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from mjosc.benchmark import sweep
from mjosc.cli import main

DISK = ["--robot", "disk", "--preset", "realistic"]


def _sweep_args(out, *extra):
    return ["sweep", *DISK, "--eps", "0.5", "--duration", "1", "--out", str(out), *extra]


def _kinematic_spec(**overrides):
    options = dict(modes=("sampled",), eps=(0.5,), gamma=(1.0,), duration=6.0,
                   starts={"kind": "grid", "x": [-1.0, 1.0, 3], "y": [-1.0, 1.0, 2], "theta": 0.4})
    options.update(overrides)
    return sweep.make_spec("kinematic", **options)


def test_metric_columns_are_the_run_metrics_flattened():
    from mjosc.physics.closed_loop import METRIC_KEYS, run_closed_loop

    assert tuple(sweep._METRIC_KEYS) == tuple(METRIC_KEYS)
    record = run_closed_loop("disk", preset="realistic", start=(0.5, 0.2, 0.1), eps=0.5, duration=0.5)
    assert tuple(sweep.flatten_metrics(record.metrics)) == sweep.METRIC_COLUMNS


def test_row_equals_mjosc_run(tmp_path, capsys):
    spec = sweep.make_spec("disk", preset="realistic", eps=(0.5,), gamma=(1.5,), duration=2.0,
                           starts={"kind": "seeded", "count": 2, "seed": 3}, chunk_size=2)
    sweep.run_sweep(spec, tmp_path, workers=1, figures=False)
    rows = sweep.read_results(tmp_path / "results.csv")  # from the CSV: repr floats read back exactly
    assert [row["run_index"] for row in rows] == [0, 1]
    for row in rows:
        start = f"{row['start_x']!r},{row['start_y']!r},{row['start_theta']!r}"
        assert main(["run", *DISK, "--start", start, "--eps", "0.5", "--gamma", "1.5", "--duration", "2",
                     "--json"]) == 0
        metrics = sweep.flatten_metrics(json.loads(capsys.readouterr().out))
        for column, value in metrics.items():
            if isinstance(value, float):
                assert row[column] == pytest.approx(value, rel=1e-9, abs=1e-12), column
            elif column == "converged":
                assert row[column] == int(value)
            else:
                assert row[column] == (value if value is not None else None), column


def _wait_for_rows(path: Path, count: int, process, timeout=60.0) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if process.poll() is not None:
            pytest.fail(f"the sweep ended before it could be interrupted: {process.stderr.read()}")
        if path.exists() and path.read_text().count("\n") > count:
            return
        time.sleep(0.02)
    pytest.fail("the sweep wrote no rows in time")


INTERRUPTED = [*DISK, "--starts", "10", "--seed", "1", "--eps", "0.5,1", "--duration", "8", "--chunk-size", "2",
               "--no-figures"]


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory) -> bytes:
    out = tmp_path_factory.mktemp("reference")
    assert main(["sweep", *INTERRUPTED, "--workers", "1", "--out", str(out)]) == 0
    return (out / "results.csv").read_bytes()


@pytest.mark.parametrize("signum, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_interrupt_and_resume_gives_the_uninterrupted_table(tmp_path, uninterrupted, signum, code):
    out = tmp_path / "interrupted"
    # two spawned workers: the signal reaches the parent, which saves, ends them and exits
    command = [sys.executable, "-m", "mjosc.cli", "sweep", *INTERRUPTED, "--workers", "2", "--out", str(out)]
    process = subprocess.Popen(command, stderr=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    _wait_for_rows(out / "results.csv", 2, process)
    process.send_signal(signum)
    _, stderr = process.communicate(timeout=60)
    assert process.returncode == code
    last = stderr.strip().splitlines()[-1].split("\r")[-1]
    assert "the same command resumes" in last
    saved = sweep.read_results(out / "results.csv")
    assert 0 < len(saved) < 20  # stopped part-way, complete chunks only
    with open(out / "results.csv", "a") as handle:  # a torn line, as a kill during a write leaves
        handle.write("18,disk,realistic,sampled,1.0,1.0,1.0")
    assert main(["sweep", *INTERRUPTED, "--workers", "1", "--out", str(out)]) == 0
    assert (out / "results.csv").read_bytes() == uninterrupted


def test_resume_refuses_other_parameters(tmp_path, capsys):
    out = tmp_path / "sweep"
    args = ["sweep", "--robot", "kinematic", "--grid", "0.5:1:2,0.5:1:2,0", "--duration", "2", "--out", str(out),
            "--no-figures"]
    assert main([*args, "--eps", "0.5"]) == 0
    before = (out / "results.csv").read_bytes()
    capsys.readouterr()
    assert main([*args, "--eps", "1"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "eps" in err and "--fresh" in err
    assert (out / "results.csv").read_bytes() == before
    assert main([*args, "--eps", "0.5"]) == 0  # the same sweep: all rows reused
    assert "0 now, 4 resumed" in capsys.readouterr().out
    assert main([*args, "--eps", "1", "--fresh"]) == 0
    assert {row["eps"] for row in sweep.read_results(out / "results.csv")} == {1.0}


@pytest.mark.parametrize("bad, word", [
    (["--eps", "0.5,-1"], "eps"),
    (["--eps", "0.5003"], "physics steps"),
    (["--eps", "0.5", "--friction", "1,nan"], "--friction"),
    (["--eps", "0.5", "--mass", "0"], "--mass"),
    (["--eps", "0.5", "--gamma", "1,0"], "--gamma"),
    (["--eps", "0.5", "--mode", "sampled,exact"], "mode"),
    (["--eps", "0.5", "--grid", "0:1:2,0:1:2.5,0"], "count"),
    (["--eps", "0.5", "--starts", "0"], "--starts"),
])
def test_bad_parameter_exits_2_before_any_run(tmp_path, capsys, bad, word):
    out = tmp_path / "sweep"
    starts = [] if "--starts" in bad or "--grid" in bad else ["--starts", "2"]
    assert main(["sweep", *DISK, "--duration", "1", "--out", str(out), *starts, *bad]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and word in err
    assert not out.exists()


@pytest.mark.parametrize("robot, words", [
    (["--robot", "disk", "--preset", "ideal", "--limits", "fit"], ["--limits 'fit'", "speed bounds"]),
    (["--robot", "diffdrive", "--preset", "realistic", "--mode", "classical"], ["--limits fit", "--mode"]),
    (["--robot", "disk", "--preset", "realistic", "--mode", "sampled,classical", "--limits", "fit"],
     ["--limits fit", "--mode"]),
])
def test_limits_that_cannot_run_exit_2_before_any_run(tmp_path, capsys, robot, words):
    out = tmp_path / "sweep"
    assert main(["sweep", *robot, "--starts", "3", "--eps", "0.5", "--duration", "6", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and all(word in err for word in words), err
    assert not out.exists()


def test_limits_are_resolved_once_for_the_robot_and_kept_as_given_in_sweep_json():
    def spec(robot, preset, **options):
        return sweep.make_spec(robot, preset=preset, eps=(0.5,), duration=1.0,
                               starts={"kind": "seeded", "count": 1, "seed": 0}, **options)

    assert spec("disk", "ideal").limit_mode == "off"
    realistic = spec("diffdrive", "realistic")
    assert realistic.limit_mode == "fit" and sweep.run_settings(realistic)["limits"] == "fit"
    assert realistic.to_dict()["limits"] is None and "limit_mode" not in realistic.to_dict()
    clipped = spec("diffdrive", "realistic", modes=("classical",), limits="clip")
    assert clipped.limit_mode == "clip" and clipped.to_dict()["limits"] == "clip"
    assert _kinematic_spec().limit_mode is None
    with pytest.raises(sweep.MjoscError, match="--mode"):
        spec("diffdrive", "realistic", modes=("classical",))


def test_failed_robot_gets_its_own_row(tmp_path):
    # 10 mg under eq. S1's jumping commands: the servos' torques give MuJoCo a bad acceleration, it resets the run
    spec = sweep.make_spec("disk", preset="realistic", eps=(0.5,), mass=(1.05, 1e-5), duration=2.0,
                           starts={"kind": "seeded", "count": 2, "seed": 0}, chunk_size=4, limits="clip")
    result = sweep.run_sweep(spec, tmp_path, workers=1, figures=False)
    by_mass = {mass: [row for row in result.rows if row["mass"] == mass] for mass in (1.05, 1e-5)}
    assert all(row["failed"] == 1 and "BADQACC" in row["warnings"] and row["converged"] == 0
               for row in by_mass[1e-5])
    assert all(row["failed"] == 0 and row["final_pose_error_position"] is not None for row in by_mass[1.05])


def test_kinematic_rows_equal_simulate(tmp_path):
    from mjosc import OscillatingFeedback, simulate
    from mjosc.theory.lyapunov import scaled
    from mjosc.theory.systems import brockett
    from mjosc.unicycle.coords import pose_to_brockett

    spec = _kinematic_spec(modes=("sampled", "classical"), rtol=1e-9, atol=1e-11)
    result = sweep.run_sweep(spec, tmp_path, workers=1, figures=False)
    assert len(result.rows) == 12
    system = brockett()
    for row in result.rows:
        x0 = pose_to_brockett((row["start_x"], row["start_y"], row["start_theta"]))
        feedback = OscillatingFeedback(system, 0.5, scaled(1.0), row["mode"])
        final = simulate(system, feedback, x0, 6.0, rtol=1e-9, atol=1e-11).x[-1]
        assert row["final_brockett_norm"] == pytest.approx(np.linalg.norm(final), rel=1e-9, abs=1e-13)
        if row["mode"] == "sampled":  # each ideal interval maps x to (1 - gamma eps) x
            assert row["decay_rate"] == pytest.approx(-math.log(1 - 0.5) / 0.5, rel=1e-9)


def test_grid_starts_and_figures(tmp_path):
    spec = _kinematic_spec(eps=(0.5, 1.0), modes=("classical",), rtol=1e-8, atol=1e-10)
    result = sweep.run_sweep(spec, tmp_path, workers=1)
    starts = np.array([[r["start_x"], r["start_y"], r["start_theta"]] for r in result.rows[:6]])
    np.testing.assert_array_equal(starts[:, 0], [-1, 0, 1, -1, 0, 1])
    np.testing.assert_array_equal(starts[:, 1], [-1, -1, -1, 1, 1, 1])
    assert sorted(p.name for p in result.figures) == ["convergence_map.png", "rate_map.png", "success.png"]
    assert all(p.stat().st_size > 10_000 for p in result.figures)
    assert "| classical | 0.5 |" in (tmp_path / "summary.md").read_text()


def test_seeded_starts_do_not_depend_on_the_count():
    few = sweep.start_poses(_kinematic_spec(starts={"kind": "seeded", "count": 3, "seed": 5}))
    many = sweep.start_poses(_kinematic_spec(starts={"kind": "seeded", "count": 50, "seed": 5}))
    np.testing.assert_array_equal(few, many[:3])
    radius = np.hypot(many[:, 0], many[:, 1])
    assert radius.min() >= 0.5 and radius.max() <= 1.0


def test_ray_executor_gives_the_same_rows(tmp_path):
    pytest.importorskip("ray", reason="Ray is the optional extra mjosc[ray]; pip install 'mjosc[ray]' to test it")
    args = [*DISK, "--starts", "3", "--eps", "0.5,1", "--duration", "2", "--chunk-size", "2", "--workers", "2",
            "--no-figures"]
    assert main(["sweep", *args, "--out", str(tmp_path / "local")]) == 0
    assert main(["sweep", *args, "--executor", "ray", "--out", str(tmp_path / "ray")]) == 0
    assert (tmp_path / "ray" / "results.csv").read_bytes() == (tmp_path / "local" / "results.csv").read_bytes()


def test_swept_friction_reaches_the_disks_tyre_floor_pair():
    """--friction sets the disk's contact pair (MuJoCo takes a pair's friction, not the geoms'),
    and a lower friction changes the run."""
    from mjosc.physics.closed_loop import run_closed_loop

    low = sweep._physics_robot("disk", "realistic", 0.3, 1.05, None)
    assert np.all(low.model.pair_friction[:, :2] == 0.3)
    runs = [run_closed_loop(sweep._physics_robot("disk", "realistic", mu, 1.05, None), start=(1.0, 1.0, 0.5),
                            eps=0.5, duration=1.0, limits="clip") for mu in (0.3, 1.0)]
    assert runs[0].metrics["lateral_slip_rms"] > 1.2 * runs[1].metrics["lateral_slip_rms"]


def test_a_stalled_classical_run_is_failed_in_its_own_row(tmp_path, monkeypatch):
    """A classical solution whose solver exceeds the evaluation budget (its gains chattering on a
    switching set, as from some starts at eps 1 and 1.5) is a failed row saying so; the others go on."""
    from mjosc.benchmark import sweep_kinematic

    monkeypatch.setattr(sweep_kinematic, "CLASSICAL_MAX_EVALUATIONS", 500)  # a 6 s run needs more
    spec = _kinematic_spec(modes=("sampled", "classical"), rtol=1e-9, atol=1e-11)
    rows = sweep.run_sweep(spec, tmp_path, workers=1, figures=False).rows
    classical = [row for row in rows if row["mode"] == "classical"]
    assert classical and all(row["failed"] == 1 and "stalled" in row["failure"] for row in classical)
    assert all(row["failed"] == 0 for row in rows if row["mode"] == "sampled")


def test_decay_rate_off_the_output_grid():
    """eps need not divide the output grid (a classical run's): |x| is interpolated at the instants."""
    t = np.linspace(0.0, 20.0, 14 * 39 + 1)  # the grid of 14 intervals of 20 / 14 s
    norms = np.exp(-0.5 * t)
    assert sweep.decay_rate(t, norms, 1.5) == pytest.approx(0.5, rel=1e-3)
    assert sweep.decay_rate(t, norms, 20.0 / 14) == pytest.approx(0.5, rel=1e-12)  # on the grid: exact
