"""``mjosc compare``: same seeded starts for every controller, honest success, outputs all or nothing."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mjosc.benchmark.compare import COLUMNS, compare, run_episode, start_seeds
from mjosc.benchmark.episode import episode_metrics
from mjosc.benchmark.results import read_results_csv
from mjosc.cli import main as cli_main

CLASSICAL = ["oscillating", "polar", "pomet", "homogeneous"]
OUTPUTS = {"results.csv", "summary.md", "error_vs_time.png", "paths.png", "success.png"}


def test_cli_compare_writes_every_output_for_every_controller(tmp_path, capsys):
    out = tmp_path / "cmp"
    code = cli_main(["compare", "--env", "mjosc/Unicycle-v0", "--controllers", ",".join(CLASSICAL),
                     "--starts", "2", "--seed", "4", "--out", str(out), "--max-steps", "100", "--jobs", "2",
                     "--set", "oscillating.gamma=0.5", "--set", "oscillating.mode=classical", "--quiet", "--traces"])
    assert code == 0
    assert {p.name for p in out.iterdir()} == OUTPUTS | {"traces.npz"}
    rows = read_results_csv(out / "results.csv")
    assert list(rows[0].keys()) == COLUMNS
    assert [r["controller"] for r in rows] == [c for c in CLASSICAL for _ in range(2)]
    for i in range(2):  # every controller starts from the same seeded poses
        assert len({(r["x0"], r["y0"], r["theta0"]) for r in rows if r["start"] == i}) == 1
    assert {r["reset_seed"] for r in rows} == set(start_seeds(4, 2)) and {r["seed"] for r in rows} == {4}
    assert {(r["env_id"], r["tol_position"], r["tol_heading"], r["hold_time"]) for r in rows} == {
        ("mjosc/Unicycle-v0", 0.05, 0.05, 0.5)}
    assert all(r["mujoco_version"].startswith("4.") and r["gymnasium_version"] for r in rows)
    summary = (out / "summary.md").read_text()
    for name in CLASSICAL:
        assert f"| {name} |" in summary
    # the gains print as numbers, the env's eps filled in
    assert "`oscillating`: eps = 1.0, gamma = 0.5, mode = classical, branch = +" in summary
    assert "95 % CI" in summary
    with np.load(out / "traces.npz") as traces:
        assert list(traces["controllers"]) == CLASSICAL
        assert traces["position_error"].shape == (4, 2, 101) and traces["v_command"].shape == (4, 2, 100)
        assert traces["position_error"][0, 0, -1] == rows[0]["final_position_error"]
    for name in ("error_vs_time.png", "paths.png", "success.png"):
        assert (out / name).stat().st_size > 10_000
    printed = capsys.readouterr().out
    assert "| oscillating |" in printed and "results.csv" in printed


def test_rows_round_trip_and_do_not_depend_on_the_number_of_workers(tmp_path):
    kwargs = dict(starts=2, seed=9, env_kwargs={"max_episode_steps": 60}, progress=False)
    one = compare("mjosc/Unicycle-v0", "oscillating,polar", out=tmp_path / "one", jobs=1, **kwargs)
    two = compare("mjosc/Unicycle-v0", "oscillating,polar", out=tmp_path / "two", jobs=2, **kwargs)
    for computed, path in ((one["rows"], tmp_path / "one"), (two["rows"], tmp_path / "two")):
        back = read_results_csv(path / "results.csv")
        for a, b in zip(computed, back):
            assert a.keys() == b.keys()
            for key in a:  # bit-identical (NaN == NaN)
                assert a[key] == b[key] or (isinstance(a[key], float) and math.isnan(a[key]) and math.isnan(b[key]))
    assert (tmp_path / "one" / "summary.md").read_text() == (tmp_path / "two" / "summary.md").read_text()


def test_episode_metrics_are_computed_from_the_trace():
    _, trace = run_episode("mjosc/Unicycle-v0", "oscillating", 123, env_kwargs={"max_episode_steps": 80})
    row = episode_metrics(trace, tol_position=0.05, tol_heading=0.05, hold_time=0.5)
    assert row["steps"] == 80 and row["duration"] == pytest.approx(4.0)
    assert row["success"] == 1 and row["reached"] == 1
    inside = (trace.position_error <= 0.05) & (trace.heading_error <= 0.05)
    k = int(round(row["time_to_tolerance"] / 0.05))
    assert not inside[k - 1] and np.all(inside[k:])
    assert row["time_reached"] <= row["time_to_tolerance"]
    assert row["final_position_error"] == trace.position_error[-1] < 1e-3
    assert 0 < row["peak_v"] <= 5.0 and 0 < row["peak_w"] <= 6.0
    assert row["chattering"] > 0 and math.isnan(row["lateral_slip_rms"])
    # a tolerance the last samples miss: reached once, but no success and no time to tolerance
    tight = episode_metrics(trace, tol_position=trace.position_error[-1] / 2, tol_heading=0.05, hold_time=0.5)
    assert tight["success"] == 0 and math.isnan(tight["time_to_tolerance"])


def test_compare_on_the_rolling_disk_reports_slip(tmp_path):
    result = compare("mjosc/RollingDisk-v0", "oscillating,polar", starts=1, seed=0, out=tmp_path,
                     env_kwargs={"max_episode_steps": 150}, jobs=1, progress=False)
    for row in result["rows"]:
        assert row["success"] == 1
        assert row["final_position_error"] <= row["tol_position"] and row["final_heading_error"] <= row["tol_heading"]
        assert 0 <= row["lateral_slip_rms"] < 0.05 and row["twin_deviation_max"] < 0.2
    assert "lateral slip" in (tmp_path / "summary.md").read_text()


@pytest.mark.parametrize("argv,message", [
    (["--controllers", "oscillating,lqr"], "unknown controller 'lqr'"),
    (["--env", "mjosc/Nope-v0"], "unknown environment"),
    (["--starts", "0"], "--starts must be >= 1"),
    (["--seed=-1"], "--seed must be >= 0"),
    (["--controllers", "ppo", "--ppo-policy", "missing.zip"], "not found"),
    (["--preset", "ideal"], "--preset applies to the MuJoCo envs"),
    (["--set", "oscillating.gamma"], "--set needs CONTROLLER.GAIN=VALUE"),
    (["--set", "oscillating.gamma=abc"], "bad parameters for controller 'oscillating'"),
    (["--controllers", "polar", "--set", "polar.k_rho=-1"], "polar gains need"),
    (["--controllers", "polar", "--set", "pomet.k1=1"], "not among the controllers"),
])
def test_bad_input_exits_2_with_one_line_and_writes_nothing(tmp_path, capsys, argv, message):
    out = tmp_path / "never"
    code = cli_main(["compare", "--out", str(out), "--quiet", *argv])
    err = capsys.readouterr().err
    assert code == 2
    assert message in err and err.count("\n") == 1
    assert not out.exists()


def test_library_errors_name_parameters_not_flags():
    with pytest.raises(ValueError) as info:
        compare("mjosc/Unicycle-v0", "polar", starts=0, out="unused", progress=False)
    assert "starts" in str(info.value) and "--" not in str(info.value)
    with pytest.raises(ValueError) as info:
        compare("mjosc/Unicycle-v0", "", out="unused", progress=False)
    assert "--" not in str(info.value)


def test_an_unwritable_output_directory_fails_before_any_episode(tmp_path, capsys, monkeypatch):
    import mjosc.benchmark.compare as compare_module

    def never(*args, **kwargs):
        raise AssertionError("an episode ran")

    monkeypatch.setattr(compare_module, "run_all", never)
    blocker = tmp_path / "file"
    blocker.write_text("")
    code = cli_main(["compare", "--out", str(blocker / "sub"), "--quiet", "--controllers", "polar"])
    assert code == 2 and "is a file, not a folder" in capsys.readouterr().err


def test_a_failure_while_writing_leaves_every_old_output_in_place(tmp_path, monkeypatch):
    import mjosc.benchmark.figures as figures_module

    kwargs = dict(starts=1, seed=0, out=tmp_path, env_kwargs={"max_episode_steps": 20}, jobs=1, progress=False)
    compare("mjosc/Unicycle-v0", "polar", **kwargs)
    before = {p.name: p.read_bytes() for p in tmp_path.iterdir()}

    def broken(*args, **kwargs):
        raise RuntimeError("injected plotting failure")

    monkeypatch.setattr(figures_module, "plot_success", broken)
    with pytest.raises(RuntimeError, match="injected"):
        compare("mjosc/Unicycle-v0", "polar,oscillating", **kwargs)
    assert {p.name: p.read_bytes() for p in tmp_path.iterdir()} == before


def test_max_episode_steps_also_lengthens_an_env_that_ends_its_episodes_itself():
    from mjosc.benchmark.compare import check_request

    def options(env_id, **env_kwargs):
        return check_request(env_id, "polar", starts=1, seed=0, env_kwargs=env_kwargs).env_kwargs

    assert options("mjosc/DiffDrive-v0", max_episode_steps=2000) == {"max_episode_steps": 2000, "episode_steps": 2000}
    assert options("mjosc/DiffDrive-v0", max_episode_steps=2000, episode_steps=50)["episode_steps"] == 50
    assert options("mjosc/DiffDrive-v0") == {}
    assert options("mjosc/Unicycle-v0", max_episode_steps=2000) == {"max_episode_steps": 2000}  # a TimeLimit
