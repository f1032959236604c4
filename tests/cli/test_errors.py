"""The command line's error contract: exit 2 (1 for a run that failed physically), one line on
stderr, no traceback, nothing left behind; SIGINT 130 and SIGTERM 143."""

from __future__ import annotations

import signal
import subprocess
import sys
import time

import pytest

from mjosc.cli import main

SIM = ["simulate", "--system", "brockett", "--x0", "1,1,1"]
RUN = ["run", "--robot", "disk", "--start", "1,1,0.5"]


def one_error_line(capsys, rc, expected_rc=2, *, contains=()):
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert rc == expected_rc, err
    assert len(lines) == 1, err
    assert "Traceback" not in err and "Warning" not in err
    for text in contains:
        assert text in lines[0], lines[0]
    return lines[0]


def listing(folder):
    return sorted(p.relative_to(folder).as_posix() for p in folder.rglob("*"))


# -- numbers that size an array or a loop, and their neighbours ---------------
@pytest.mark.parametrize("argv, blamed", [
    (SIM + ["--eps", "1e-300", "--t-final", "2"], "--eps"),
    (SIM + ["--eps", "1e-6", "--t-final", "2"], "limit 1,000,000"),
    (SIM + ["--eps", "1", "--t-final", "1e308"], "--t-final"),
    (SIM + ["--eps", "1", "--t-final", "1e9"], "limit 1,000,000"),
    (SIM + ["--eps", "1", "--t-final", "1e7"], "--t-final"),
    (SIM + ["--eps", "0.005", "--t-final", "1000"], "output grid"),
    (SIM + ["--eps", "1", "--t-final", "inf"], "--t-final"),
    (SIM + ["--eps", "1e308", "--t-final", "1"], "gamma eps"),
    (SIM + ["--eps", "3", "--t-final", "30"], "1 - 3 = -2"),
    (SIM + ["--eps", "2", "--t-final", "4"], "gamma eps"),
    (SIM + ["--eps", "1", "--gamma", "2", "--t-final", "4"], "gamma eps"),
    (SIM + ["--eps", "1", "--t-final", "2", "--rtol", "nan"], "--rtol"),
    (SIM + ["--eps", "1", "--t-final", "2", "--atol", "-1"], "--atol"),
    (RUN + ["--eps", "1e-300", "--duration", "1"], "--eps"),
    (RUN + ["--eps", "1e-4", "--duration", "1"], "physics step"),
    (RUN + ["--eps", "1e308", "--duration", "1"], "--eps"),
    (RUN + ["--eps", "1e10", "--duration", "1"], "limit 50,000,000"),
    (RUN + ["--eps", "0.5", "--duration", "1e9"], "--duration"),
    (RUN + ["--eps", "0.5", "--duration", "1e308"], "--duration"),
    (RUN + ["--eps", "3", "--duration", "1"], "gamma eps"),
    (["run", "--robot", "disk", "--start", "1e30,0,0", "--eps", "0.5", "--duration", "1"], "--start"),
    (["run", "--robot", "disk", "--start", "1,1,0.5", "--goal", "0,1e7,0", "--eps", "0.5", "--duration", "1"],
     "--goal"),
])
def test_sizes_are_bounded_before_any_work(argv, blamed, capsys, in_tmp_dir):
    started = time.perf_counter()
    line = one_error_line(capsys, main(argv), contains=[blamed])
    assert "Maximum allowed size" not in line and "MemoryError" not in line
    assert time.perf_counter() - started < 20
    assert listing(in_tmp_dir) == []  # no MUJOCO_LOG.TXT, no output


def test_neighbours_of_the_limits_run(capsys):
    # just inside the limits the commands work
    assert main(SIM + ["--eps", "1.99", "--t-final", "4", "--json"]) == 0
    assert main(SIM + ["--eps", "1", "--t-final", "2000"]) == 0
    capsys.readouterr()


# -- minus-infinity values -----------------------------------------------------
@pytest.mark.parametrize("argv, blamed", [
    (SIM + ["--eps", "-inf", "--t-final", "2"], "--eps"),
    (SIM + ["--eps", "-Infinity", "--t-final", "2"], "--eps"),
    (SIM + ["--eps", "-nan", "--t-final", "2"], "--eps"),
    (["simulate", "--system", "brockett", "--x0", "-inf,1,1", "--eps", "1", "--t-final", "2"], "--x0"),
    (SIM + ["--eps", "1", "--t-final", "-inf"], "--t-final"),
    (["run", "--robot", "disk", "--start", "-inf,0,0", "--eps", "0.5", "--duration", "1"], "--start"),
    (["compare", "--out", "o", "--eps", "-inf"], "--eps"),
])
def test_minus_inf_is_a_value(argv, blamed, capsys, in_tmp_dir):
    line = one_error_line(capsys, main(argv), contains=[blamed, "finite"])
    assert "expected one argument" not in line
    assert listing(in_tmp_dir) == []


# -- huge finite inputs: one line, no numpy noise, the right option ------------
@pytest.mark.parametrize("argv, blamed", [
    (["simulate", "--system", "brockett", "--x0", "1e300,1,1", "--eps", "0.5", "--t-final", "3"], "not finite"),
    (["simulate", "--system", "unicycle", "--x0", "1e300,1,1", "--eps", "0.5", "--t-final", "3"], "x = [1e+300"),
    (["simulate", "--system", "integrator3", "--x0", "1e200,1,1,1,1,1", "--eps", "0.5", "--t-final", "3"],
     "x = [1e+200"),
    (SIM + ["--eps", "0.5", "--gamma", "1e300", "--t-final", "3"], "gamma eps"),
    (RUN + ["--eps", "0.5", "--gamma", "1e300", "--duration", "1"], "gamma eps"),
])
def test_huge_finite_inputs_one_line(argv, blamed, capsys, in_tmp_dir):
    line = one_error_line(capsys, main(argv), contains=[blamed])
    assert len(line) < 400
    assert listing(in_tmp_dir) == []


def test_large_but_representable_state_works(capsys):
    assert main(["simulate", "--system", "brockett", "--x0", "1e100,1e100,1e100", "--eps", "1", "--t-final", "2",
                 "--mode", "sampled", "--branch", "+", "--json"]) == 0
    capsys.readouterr()


# -- output paths --------------------------------------------------------------
def _paper(out, *extra):
    return ["paper", "--out", out, "--t-final", "1", *extra]


def _render(out):
    return RUN + ["--eps", "0.5", "--duration", "0.5", "--out", out, "--quiet"]


def _render_cmd(out):
    return ["render", *_render(out)[1:]]


def _compare(out, *extra):
    return ["compare", "--out", out, "--starts", "1", "--max-steps", "2", "--controllers", "polar", "--quiet",
            "--jobs", "1", *extra]


@pytest.mark.parametrize("make_argv, out, problem", [
    (_paper, "afile", "is a file"),
    (_paper, "", "must name a path"),
    (_paper, "/sys/mjosc-out", "cannot write"),
    (_paper, "afile/below", "is a file"),
    (_render_cmd, "adir.mp4", "is a folder"),
    (_render_cmd, "", "must name a path"),
    (_render_cmd, "/sys/video.mp4", "cannot write"),
    (_render_cmd, "afile/video.mp4", "is a file"),
    (_compare, "afile", "is a file"),
    (_compare, "", "must name a path"),
    (_compare, "/sys/mjosc-out", "cannot write"),
])
def test_output_paths_fail_before_any_work(make_argv, out, problem, capsys, in_tmp_dir):
    (in_tmp_dir / "afile").write_text("keep")
    (in_tmp_dir / "adir.mp4").mkdir()
    before = listing(in_tmp_dir)
    started = time.perf_counter()
    one_error_line(capsys, main(make_argv(out)), contains=["--out", problem])
    assert time.perf_counter() - started < 10  # before the simulation
    assert listing(in_tmp_dir) == before
    assert (in_tmp_dir / "afile").read_text() == "keep"


@pytest.mark.parametrize("argv, blamed", [
    (_paper("new/deeper", "--t-final", "1e9"), "--t-final"),
    (_paper("new/deeper", "--t-final", "-1"), "--t-final"),
    (_compare("new/deeper", "--seed=-1"), "--seed"),
    (_compare("new/deeper", "--starts", "0"), "--starts"),
    (_compare("new/deeper", "--set", "nosuch.gain=1"), ""),
])
def test_failed_command_leaves_no_folder(argv, blamed, capsys, in_tmp_dir):
    one_error_line(capsys, main(argv), contains=[blamed])
    assert listing(in_tmp_dir) == []


def test_paper_short_t_final_clips_the_table(capsys, in_tmp_dir):
    assert main(["paper", "--out", "p", "--t-final", "1.5"]) == 0
    out = capsys.readouterr().out
    header = (in_tmp_dir / "p" / "paper_table.csv").read_text().splitlines()[0]
    assert header == "mode,x0,|x(1)|,|x(1.5)|,rate (1/s)"
    assert "|x(2)|" not in out


# -- --fit-limits ----------------------------------------------------------------
@pytest.mark.parametrize("extra, dropped", [
    (["--eps", "0.5"], "--eps"),
    (["--gamma", "3"], "--gamma"),
    (["--eps", "0.5", "--gamma", "3"], "--eps and --gamma"),
])
def test_fit_limits_never_replaces_explicit_values(extra, dropped, capsys, in_tmp_dir):
    argv = ["run", "--robot", "diffdrive", "--preset", "realistic", "--start", "1,1,0.5", "--fit-limits",
            "--duration", "1", *extra]
    one_error_line(capsys, main(argv), contains=[f"drop {dropped}"])


def test_fit_limits_failure_names_real_options(capsys, in_tmp_dir):
    argv = ["run", "--robot", "diffdrive", "--preset", "realistic", "--start", "1e5,1,0.5", "--fit-limits",
            "--duration", "1"]
    line = one_error_line(capsys, main(argv), contains=["--fit-limits", "--start", "--eps"])
    assert "eps_max" not in line


# -- a run that fails physically: exit 1, no stray MuJoCo log ---------------------
def test_physical_failure_exits_1_without_mujoco_log(capsys, in_tmp_dir):
    rc = main(["run", "--robot", "disk", "--start", "1e5,0,0", "--eps", "0.5", "--duration", "0.5"])
    out = capsys.readouterr().out
    assert rc in (0, 1)
    if rc == 1:
        assert "FAILED" in out
    assert not (in_tmp_dir / "MUJOCO_LOG.TXT").exists()


# -- signals (real processes) -----------------------------------------------------
def _spawn(args, cwd):
    return subprocess.Popen([sys.executable, "-m", "mjosc.cli", *args], cwd=cwd, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)


LONG_SIM = ["simulate", "--system", "unicycle", "--x0", "1,1,1", "--eps", "0.05", "--t-final", "2000",
            "--mode", "classical"]


@pytest.mark.parametrize("sig, code, word", [(signal.SIGINT, 130, "interrupted"), (signal.SIGTERM, 143, "terminated")])
def test_signals_give_one_line(sig, code, word, tmp_path):
    # after `import mjosc` (numpy), in the command's imports (scipy) or its run, depending on the load
    proc = _spawn(LONG_SIM, tmp_path)
    time.sleep(3.0)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=60)
    # -sig: Python re-raises a handled Ctrl-C at exit when it passed an extension's start-up code;
    # a shell reports both as 128 + sig
    assert proc.returncode in (code, -sig), err
    assert err.strip().splitlines() == [f"mjosc simulate: {word}"], err


def test_sigterm_during_paper_leaves_nothing(tmp_path):
    (tmp_path / "p").mkdir()
    proc = _spawn(["paper", "--out", "p", "--t-final", "200"], tmp_path)
    time.sleep(3)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode in (143, -signal.SIGTERM), err
    assert len(err.strip().splitlines()) == 1
    assert [p.name for p in (tmp_path / "p").iterdir() if p.name.startswith(".")] == []


def test_in_process_handlers_are_restored(capsys):
    before = signal.getsignal(signal.SIGTERM)
    assert main(SIM + ["--eps", "1", "--t-final", "1"]) == 0
    assert signal.getsignal(signal.SIGTERM) == before
    capsys.readouterr()


def test_a_signal_while_mjosc_imports_gives_one_line(tmp_path):
    """The console script's launcher: SIGINT/SIGTERM during ``import mjosc`` is one line, 130/143."""
    import signal
    import subprocess
    import sys
    import time

    for sig, code, word in ((signal.SIGINT, 130, "interrupted"), (signal.SIGTERM, 143, "terminated")):
        # the child says when Python itself is up (a signal in the interpreter's own start-up is
        # not ours to handle), then imports the launcher and mjosc
        code_text = "import os, sys; os.write(1, b'up\\n'); import mjosc_launcher; sys.exit(mjosc_launcher.main())"
        child = subprocess.Popen([sys.executable, "-c", code_text, "simulate", "--help"], cwd=tmp_path,
                                 stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                 env={**__import__("os").environ, "PYTHONPATH": str(__import__("pathlib").Path(
                                     __file__).resolve().parents[2])})
        assert child.stdout.readline() == "up\n"
        time.sleep(0.02)  # inside the imports (they take a few tenths of a second)
        child.send_signal(sig)
        _, err = child.communicate(timeout=60)
        if child.returncode == 0:  # the imports were faster than the signal: nothing to check
            continue
        assert child.returncode == code, err
        assert err.count("\n") == 1 and word in err and "Traceback" not in err


def test_an_interrupt_in_a_constructor_gives_one_line(tmp_path):
    """Ctrl-C inside a constructor (as in pyparsing's while matplotlib imports) leaves a half-built
    object whose ``__del__`` fails once the traceback is freed: still one line and 130."""
    import subprocess
    import sys

    code_text = (
        "import sys, mjosc.cli as cli\n"
        "class HalfBuilt:\n"
        "    def __init__(self):\n"
        "        raise KeyboardInterrupt\n"
        "    def __del__(self):\n"
        "        self.expr\n"
        "cli._run = lambda argv, command: HalfBuilt()\n"
        "sys.exit(cli.main())\n")
    child = subprocess.run([sys.executable, "-c", code_text, "compare"], cwd=tmp_path, capture_output=True,
                           text=True, timeout=120)
    assert child.returncode == 130, child.stderr
    assert child.stderr == "mjosc compare: interrupted\n"
