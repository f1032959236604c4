"""The core CLI: mjosc simulate and mjosc paper."""

import csv
import json
import subprocess
import sys

import numpy as np
import pytest

from mjosc.cli import main


def run_cli(*args):
    return subprocess.run([sys.executable, "-m", "mjosc.cli", *args], capture_output=True, text=True, timeout=300)


@pytest.mark.parametrize("command", ["simulate", "sweep", "run", "render", "demo", "compare"])
def test_building_a_parser_does_not_import_mujoco(command):
    code = (f"import sys; from mjosc.cli import build_parser; build_parser({command!r}); "
            "print('mujoco' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "False"


def test_the_parsers_names_are_the_registries():
    from mjosc.physics import names
    from mjosc.physics.closed_loop import LIMIT_MODES, STEPPINGS
    from mjosc.physics.robots import ROBOTS
    from mjosc.physics.robots.base import CHASSIS, PRESETS
    from mjosc.physics.robots.sensing import KINDS

    assert names.ROBOT_NAMES == tuple(ROBOTS)
    assert (names.PRESETS, names.CHASSIS, names.STEPPINGS, names.LIMIT_MODES, names.SENSING_KINDS) == (
        PRESETS, CHASSIS, STEPPINGS, LIMIT_MODES, KINDS)


@pytest.mark.parametrize("options, default_eps", [
    ([], True),  # the standard run: the ideal disk, eq. S1 at eps 0.5
    (["--preset", "realistic"], False),  # limits fit by default: the limit-aware design plans its intervals
    (["--preset", "realistic", "--limits", "clip"], True),
    (["--preset", "realistic", "--limits", "off"], True),
    (["--robot", "diffdrive", "--preset", "realistic"], False),
    (["--robot", "diffdrive", "--preset", "realistic", "--fit-limits"], False),
    (["--preset", "ideal", "--limits", "fit"], True),  # refused by the run, naming --limits
    (["--robot", "car"], True),
])
def test_demo_defaults_eps_unless_its_limits_resolve_to_fit(options, default_eps):
    from mjosc.cli import build_parser
    from mjosc.cli.demo import _takes_the_default_eps

    assert _takes_the_default_eps(build_parser("demo").parse_args(["demo", *options])) is default_eps


def test_simulate_json_report(capsys):
    assert main(["simulate", "--system", "brockett", "--x0", "1,1,1", "--eps", "1", "--t-final", "3",
                 "--report-times", "0,0.5,1,2", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert [r["t"] for r in out["report"]] == [0.0, 0.5, 1.0, 2.0]
    assert out["report"][0]["x"] == [1.0, 1.0, 1.0]
    # eps = 1 reaches the origin in one sampled interval
    assert out["report"][2]["norm"] < 1e-12
    assert out["final"]["t"] == 3.0
    assert out["report"][1]["norm"] == pytest.approx(np.linalg.norm(out["report"][1]["x"]))


def test_simulate_classical_matches_api(capsys):
    import mjosc

    assert main(["simulate", "--system", "unicycle", "--x0", "0.5,-0.3,0.4", "--eps", "0.5", "--t-final", "4",
                 "--mode", "classical", "--report-times", "2", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    u = mjosc.theory.systems.unicycle()
    tr = mjosc.simulate(u, mjosc.OscillatingFeedback(u, 0.5, mode="classical"), [0.5, -0.3, 0.4], 4.0)
    np.testing.assert_allclose(out["report"][0]["x"], tr.at([2.0])[0], atol=1e-9)


def test_negative_values_need_no_equals_sign(capsys):
    assert main(["simulate", "--system", "brockett", "--x0", "-1,-0.5,.2", "--eps", "1", "--t-final", "1",
                 "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["x0"] == [-1.0, -0.5, 0.2]


def test_broken_pipe_is_quiet():
    cmd = f"{sys.executable} -m mjosc.cli simulate --system brockett --x0 1,1,1 --eps 0.01 --t-final 30 " \
          "--report-times " + ",".join(str(i / 10) for i in range(300)) + " | head -n 2"
    result = subprocess.run(["bash", "-c", cmd], capture_output=True, text=True, timeout=300)
    assert "Traceback" not in result.stderr and len(result.stdout.splitlines()) == 2


def test_simulate_table(capsys):
    assert main(["simulate", "--system", "integrator3", "--x0", "1,0,0,0,0,1", "--eps", "0.5", "--t-final", "1"]) == 0
    out = capsys.readouterr().out
    assert "x12" in out and "|x|" in out


@pytest.mark.parametrize("args, message", [
    (["--system", "brockett", "--x0", "1,1", "--eps", "1", "--t-final", "2"], "needs 3"),
    (["--system", "brockett", "--x0", "1,1,1", "--eps", "0", "--t-final", "2"], "--eps"),
    (["--system", "brockett", "--x0", "1,1,1", "--eps", "-1", "--t-final", "2"], "--eps"),
    (["--system", "brockett", "--x0", "1,nan,1", "--eps", "1", "--t-final", "2"], "finite"),
    (["--system", "plane", "--x0", "1,1,1", "--eps", "1", "--t-final", "2"], "unknown system"),
    (["--system", "brockett", "--x0", "1,1,1", "--eps", "1", "--t-final", "2", "--branch", "max"], "unknown branch"),
    (["--system", "brockett", "--x0", "1,1,1", "--eps", "1", "--t-final", "2", "--mode", "x"], "unknown mode"),
    (["--system", "brockett", "--x0", "1,1,1", "--eps", "1", "--t-final", "2", "--report-times", "5"], "report-times"),
])
def test_simulate_bad_input_exits_2_one_line(args, message):
    result = run_cli("simulate", *args)
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0]
    assert "Traceback" not in result.stderr


def test_paper_writes_figures_and_table(tmp_path):
    result = run_cli("paper", "--out", str(tmp_path))
    assert result.returncode == 0, result.stderr
    pngs = sorted(p.name for p in tmp_path.glob("*.png"))
    assert len(pngs) == 9 and "decay.png" in pngs
    for p in tmp_path.glob("*.png"):
        assert p.stat().st_size > 10_000
    rows = list(csv.DictReader(open(tmp_path / "paper_table.csv")))
    assert [r["mode"] for r in rows] == ["classical", "classical", "sampled", "sampled"]
    for r in rows[:2]:
        norms = [float(r[f"|x({t})|"]) for t in (1, 2, 5, 10, 20)]
        assert all(a > b for a, b in zip(norms, norms[1:]))
        assert 0.35 < float(r["rate (1/s)"]) < 0.7
    for r in rows[2:]:
        assert float(r["|x(1)|"]) < 1e-12 and r["rate (1/s)"] == "inf"
    assert not list(tmp_path.glob(".*"))  # no temporary files left
