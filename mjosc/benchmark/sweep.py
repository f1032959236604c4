"""Parameter sweeps of the oscillating feedback: many closed loops, one table, resumable.

:func:`run_sweep` is what ``mjosc sweep`` calls.  A sweep is the Cartesian
product of lists (``mode``, ``eps``, ``gamma``, ``friction``, ``mass``) over a
set of starts: seeded random starts in an annulus around the goal, or a grid
of the start plane at a fixed heading.  Each run is one row of
``DIR/results.csv`` (floats written with ``repr``: they read back exactly).

Robots: ``disk`` and ``diffdrive`` are the MuJoCo robots
(:func:`mjosc.physics.closed_loop.run_closed_loop`, the same loop as
``mjosc run``); ``kinematic`` is the ideal unicycle in Brockett coordinates
(:func:`mjosc.simulate`: the exact closed form, batched over the starts, in
sampled mode; the ODE solver in classical mode).

Resuming.  The runs are cut into fixed chunks of ``chunk_size`` consecutive
run indices; each finished chunk is appended to the table in one write,
flushed and fsynced.  ``DIR/sweep.json`` holds the sweep's parameters; the
same sweep on the same DIR reads the table, drops a torn last line and any
incomplete chunk, and runs only the chunks that are missing.  When all runs
are in, the table is rewritten sorted by ``run_index`` (atomically), so a
resumed sweep gives the same file, byte for byte, as an uninterrupted one.

Columns (``COLUMNS``)
---------------------
========================  ==============================================================
run_index                 position in the sweep's product (mode, eps, gamma, friction, mass, start)
robot, preset             the robot and its preset (empty preset for kinematic)
mode, eps, gamma          the feedback: sampled/classical, sampling interval (s), Lyapunov scale (1/s)
friction, mass            sliding friction of the wheel contacts, total robot mass (kg); empty for kinematic
duration                  simulated time (s)
start_index               index of the start (seeded: i-th draw; grid: row-major, x fastest)
start_x/_y/_theta         the start pose in the world frame (m, m, rad)
final_pose_error_*, ...   the run's metrics (``METRIC_KEYS`` of ``mjosc run``, nested ones flattened);
                          empty where a metric does not apply (kinematic: no slip or twin)
warnings                  MuJoCo warnings as ``NAME=count;...``
time_to_tolerance         first time after which the pose error stays within the tolerances (s), empty if never
decay_rate                least-squares slope of -ln|x(t_j)| over the sampling instants t_j (1/s),
                          counting only |x(t_j)| > 1e-12 |x(0)| (ideal sampled: -ln(1 - gamma eps) / eps)
failed, failure           1 and the reason when MuJoCo reset the run, warned, or the run raised an error
========================  ==============================================================
"""

from __future__ import annotations

import csv
import io
import itertools
import json
import math
import os
import signal
import sys
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from mjosc import checks
from mjosc._io import atomic_path
from mjosc.errors import MjoscError
from mjosc.physics.metrics import METRIC_KEYS as _METRIC_KEYS
from mjosc.unicycle import tolerance

ROBOT_NAMES = ("disk", "diffdrive", "kinematic")
SWEPT = ("mode", "eps", "gamma", "friction", "mass")
UNITS = {"eps": "s", "gamma": "1/s", "friction": "", "mass": "kg"}
PARAMETER_COLUMNS = ("run_index", "robot", "preset", "mode", "eps", "gamma", "friction", "mass", "duration",
                     "start_index", "start_x", "start_y", "start_theta")
# Metrics whose value is a dict with fixed keys become one column per key.
NESTED_METRICS = {"final_pose_error": ("position", "heading"), "max_deviation": ("position", "heading")}
METRIC_COLUMNS = tuple(itertools.chain.from_iterable(
    [f"{key}_{sub}" for sub in NESTED_METRICS[key]] if key in NESTED_METRICS else [key] for key in _METRIC_KEYS))
DERIVED_COLUMNS = ("decay_rate", "failed", "failure")
COLUMNS = PARAMETER_COLUMNS + METRIC_COLUMNS + DERIVED_COLUMNS
_TEXT_COLUMNS = {"robot", "preset", "mode", "warnings", "interval_lengths", "failure"}
_INT_COLUMNS = {"run_index", "start_index", "converged", "failed"}
_RELATIVE_FLOOR = 1e-12  # |x| below this fraction of |x(0)| is machine precision, not decay


# -- the sweep's parameters ---------------------------------------------------


@dataclass(frozen=True)
class SweepSpec:
    """A validated sweep; :func:`make_spec` builds it, ``sweep.json`` stores :meth:`to_dict`."""

    robot: str
    preset: str
    modes: tuple
    eps: tuple
    gamma: tuple
    friction: tuple
    mass: tuple
    duration: float
    goal: tuple
    starts: dict
    branch: str | None = None
    chassis: str | None = None
    rtol: float = 1e-10
    atol: float = 1e-12
    tol_position: float = 0.01
    tol_heading: float = 0.02
    chunk_size: int = 8
    limits: str | None = None  # the MuJoCo runs' --limits as given (None: the robot's default, as in `mjosc run`)
    version: int = field(default=1)
    # the limits resolved for the robot once, by make_spec ("fit", "clip", "off"; None for kinematic);
    # not in sweep.json, which keeps the limits as given
    limit_mode: str | None = None

    def to_dict(self) -> dict:
        stored = asdict(self)
        del stored["limit_mode"]
        return json.loads(json.dumps(stored))  # tuples -> lists, as read back from JSON

    @property
    def swept(self) -> list[str]:
        """The parameters with more than one value."""
        return [name for name in SWEPT if len(self.values(name)) > 1]

    def values(self, name: str) -> tuple:
        return self.modes if name == "mode" else getattr(self, name)


def _number_list(values, name: str, check) -> tuple:
    values = list(values) if isinstance(values, (list, tuple)) else [values]
    if not values:
        raise MjoscError(f"--{name} needs at least one value")
    return tuple(check(value, f"--{name}") for value in values)


def _check_starts(starts: dict) -> dict:
    kind = starts.get("kind")
    if kind == "seeded":
        count = checks.whole_number(starts.get("count"), "--starts", minimum=1)
        seed = checks.whole_number(starts.get("seed", 0), "--seed", minimum=0)
        r0, r1 = (checks.nonnegative_number(r, "--radius") for r in starts.get("radius", (0.5, 1.0)))
        if r0 > r1:
            raise MjoscError(f"--radius must be R_MIN:R_MAX with R_MIN <= R_MAX, got {r0:g}:{r1:g}")
        return {"kind": kind, "count": count, "seed": seed, "radius": [r0, r1]}
    if kind == "grid":
        axes = []
        for axis in ("x", "y"):
            low, high, n = starts[axis]
            low = checks.finite_number(low, f"--grid {axis} start")
            high = checks.finite_number(high, f"--grid {axis} end")
            n = checks.whole_number(n, f"--grid {axis} count", minimum=1)
            axes.append([low, high, n])
        theta = checks.finite_number(starts["theta"], "--grid heading")
        return {"kind": kind, "x": axes[0], "y": axes[1], "theta": theta}
    raise MjoscError(f"starts must be seeded (--starts N) or a grid (--grid ...), got {starts!r}")


def make_spec(robot: str, *, preset: str | None = None, modes=("sampled",), eps, gamma=(1.0,), friction=None,
              mass=None, duration, goal=(0.0, 0.0, 0.0), starts: dict, branch: str | None = None,
              chassis: str | None = None, rtol: float = 1e-10, atol: float = 1e-12, chunk_size: int | None = None,
              tol_position: float = 0.01, tol_heading: float = 0.02, limits: str | None = None) -> SweepSpec:
    """Check every value of every list once, before any run; raises MjoscError naming the bad one."""
    from mjosc.theory.design import BRANCHES
    from mjosc.theory.feedback import MODES

    checks.choice(robot, ROBOT_NAMES, "robot")
    modes = tuple(checks.choice(mode, MODES, "mode")
                  for mode in (modes if isinstance(modes, (list, tuple)) else [modes]))
    if not modes:
        raise MjoscError("--mode needs at least one value")
    if branch is not None:
        checks.choice(branch, BRANCHES, "branch")
    eps = _number_list(eps, "eps", checks.positive_number)
    gamma = _number_list(gamma, "gamma", checks.positive_number)
    duration = checks.positive_number(duration, "--duration")
    goal = tuple(float(g) for g in checks.pose(goal, "--goal"))
    starts = _check_starts(starts)
    common = dict(rtol=checks.positive_number(rtol, "--rtol"), atol=checks.positive_number(atol, "--atol"),
                  tol_position=checks.positive_number(tol_position, "tol_position"),
                  tol_heading=checks.positive_number(tol_heading, "tol_heading"))
    if limits is not None:
        from mjosc.physics.names import LIMIT_MODES

        checks.choice(limits, LIMIT_MODES, "limits")
    if robot == "kinematic":
        if friction is not None or mass is not None or chassis is not None or limits is not None:
            raise MjoscError("--friction, --mass, --chassis and --limits are MuJoCo parameters; "
                             "the kinematic model has none")
        preset, friction, mass, limit_mode = "", (), (), None
    else:
        preset, friction, mass, limit_mode = _physics_lists(robot, preset or "ideal", eps, duration, friction,
                                                            mass, chassis, limits, modes)
    for mode, e, g in itertools.product(modes, eps, gamma):
        _feedback(e, g, mode, branch)  # a design that cannot be built fails here, not in a worker
    # the exact closed form is batched over a chunk's starts; the ODE and MuJoCo runs are one by one
    batched = robot == "kinematic" and "classical" not in modes
    chunk = checks.whole_number(chunk_size if chunk_size is not None else (64 if batched else 8),
                                "--chunk-size", minimum=1)
    return SweepSpec(robot=robot, preset=preset, modes=modes, eps=eps, gamma=gamma, friction=friction, mass=mass,
                     duration=duration, goal=goal, starts=starts, branch=branch, chassis=chassis,
                     chunk_size=chunk, limits=limits, limit_mode=limit_mode, **common)


def _physics_lists(robot, preset, eps, duration, friction, mass, chassis, limits, modes):
    """The preset, friction and mass lists of a MuJoCo sweep (defaults: the preset's own values) and its
    limit mode (:func:`mjosc.physics.limit_aware.check_limits`, as ``mjosc run`` resolves ``--limits``)."""
    from mjosc.physics.limit_aware import check_limits
    from mjosc.physics.robots import make_robot

    checks.choice(preset, ("ideal", "realistic"), "preset")
    options = {"chassis": chassis} if chassis is not None else {}
    if chassis is not None and robot != "diffdrive":
        raise MjoscError("--chassis applies to --robot diffdrive only; drop it for the disk")
    model_robot = make_robot(robot, preset=preset, **options)
    try:
        limit_mode = check_limits(limits, model_robot)
    except MjoscError as exc:
        raise exc.renamed({"limits": "--limits"}) from None
    if limit_mode == "fit" and "classical" in modes:
        default = "" if limits is not None else f" (the default on the {preset} {robot})"
        raise MjoscError(f"--limits fit{default} runs the limit-aware design, which is sampled: drop classical "
                         "from --mode or give --limits clip")
    dt = model_robot.timestep
    for e in eps:
        steps = e / dt
        if abs(steps - round(steps)) > 1e-6 * max(1.0, steps):
            raise MjoscError(f"--eps {e:g} s is not a whole number of physics steps of {dt:g} s; "
                             f"choose eps as a multiple of {dt:g}")
    if duration < dt:
        raise MjoscError(f"--duration {duration:g} s is shorter than one physics step of {dt:g} s")
    friction = ((float(model_robot.params["friction"]),) if friction is None
                else _number_list(friction, "friction", checks.positive_number))
    mass = ((_total_mass(model_robot.model),) if mass is None else _number_list(mass, "mass", checks.positive_number))
    return preset, friction, mass, limit_mode


def _feedback(eps, gamma, mode, branch):
    from mjosc.theory.feedback import OscillatingFeedback
    from mjosc.theory.lyapunov import scaled
    from mjosc.theory.systems import brockett

    return OscillatingFeedback(brockett(), eps, scaled(gamma), mode, branch=branch)


# -- starts and the plan --------------------------------------------------------


def start_poses(spec: SweepSpec) -> np.ndarray:
    """The (N, 3) world start poses; start i of a seeded sweep depends only on (seed, i)."""
    from mjosc.unicycle.coords import from_goal_frame

    starts = spec.starts
    if starts["kind"] == "grid":
        (x0, x1, nx), (y0, y1, ny) = starts["x"], starts["y"]
        xs, ys = np.linspace(x0, x1, nx), np.linspace(y0, y1, ny)
        gx, gy = np.meshgrid(xs, ys)  # row-major, x fastest
        return np.stack([gx.ravel(), gy.ravel(), np.full(gx.size, starts["theta"])], axis=-1)
    r0, r1 = starts["radius"]
    local = np.empty((starts["count"], 3))
    for i in range(starts["count"]):
        rng = np.random.default_rng([starts["seed"], i])
        radius = math.sqrt(rng.uniform(r0 * r0, r1 * r1))  # uniform in area
        bearing, heading = rng.uniform(-math.pi, math.pi, size=2)
        local[i] = radius * math.cos(bearing), radius * math.sin(bearing), heading
    return from_goal_frame(local, spec.goal)


def plan_runs(spec: SweepSpec) -> list[dict]:
    """Every run's parameters, in run_index order (the start varies fastest)."""
    poses = start_poses(spec)
    physics = spec.robot != "kinematic"
    combos = itertools.product(spec.modes, spec.eps, spec.gamma,
                               spec.friction if physics else (None,), spec.mass if physics else (None,))
    rows = []
    for mode, eps, gamma, friction, mass in combos:
        for start_index, pose in enumerate(poses):
            rows.append({
                "run_index": len(rows), "robot": spec.robot, "preset": spec.preset, "mode": mode, "eps": eps,
                "gamma": gamma, "friction": friction, "mass": mass, "duration": spec.duration,
                "start_index": start_index, "start_x": float(pose[0]), "start_y": float(pose[1]),
                "start_theta": float(pose[2]),
            })
    return rows


def run_settings(spec: SweepSpec) -> dict:
    """What :func:`run_chunk` needs besides the rows (the same for every run of the sweep)."""
    return {"goal": list(spec.goal), "branch": spec.branch, "chassis": spec.chassis, "rtol": spec.rtol,
            "atol": spec.atol, "tol_position": spec.tol_position, "tol_heading": spec.tol_heading,
            "limits": spec.limit_mode}


# -- the one call into the physics ----------------------------------------------


def run_chunk(robot: str, preset: str, parameter_rows: list[dict], settings: dict) -> list[dict]:
    """Run a chunk of the plan and return its full table rows (parameters + metrics).

    This is the sweep's only call into the simulation.  MuJoCo runs go to the
    batched engine (:func:`mjosc.physics.closed_loop.run_closed_loops`): the
    chunk's runs with the same model (friction, mass) and duration are one
    ``mujoco.batch.Batch`` on one thread (the local executor already runs a
    process per CPU), each record equal to ``mjosc run`` of its parameters.  A
    run that MuJoCo resets or warns about is a failed row while the others go
    on; a group that raises an MjoscError is run again one by one, so that
    only the runs it concerns become failed rows.
    """
    if robot == "kinematic":
        from mjosc.benchmark.sweep_kinematic import kinematic_rows

        return kinematic_rows(parameter_rows, settings)
    groups: dict = {}
    for k, params in enumerate(parameter_rows):
        groups.setdefault((params["friction"], params["mass"], params["duration"]), []).append(k)
    rows: list = [None] * len(parameter_rows)
    for (friction, mass, _), members in groups.items():
        model_robot = _physics_robot(robot, preset, friction, mass, settings["chassis"])
        group = [parameter_rows[k] for k in members]
        batched = settings["limits"] != "fit"  # the batch runs eq. S1 only
        try:
            group_rows = _batched_rows(model_robot, group, settings) if batched else None
        except MjoscError:
            group_rows = None
        if group_rows is None:
            group_rows = [_single_row(model_robot, params, settings) for params in group]
        for k, row in zip(members, group_rows):
            rows[k] = row
    return rows


def _run_options(settings: dict) -> dict:
    return dict(goal=settings["goal"], branch=settings["branch"], tol_position=settings["tol_position"],
                tol_heading=settings["tol_heading"], limits=settings["limits"])


def _batched_rows(model_robot, group: list[dict], settings: dict) -> list[dict]:
    from mjosc.physics.closed_loop import run_closed_loops

    options = _run_options(settings)
    records = run_closed_loops(
        model_robot, starts=[(p["start_x"], p["start_y"], p["start_theta"]) for p in group],
        goals=options.pop("goal"), eps=[p["eps"] for p in group], duration=group[0]["duration"],
        mode=[p["mode"] for p in group], gamma=[p["gamma"] for p in group], nthread=settings.get("nthread", 1),
        **options)
    return [record_row(params, record, settings) for params, record in zip(group, records)]


def _single_row(model_robot, params: dict, settings: dict) -> dict:
    from mjosc.physics.closed_loop import run_closed_loop

    try:
        record = run_closed_loop(model_robot, start=(params["start_x"], params["start_y"], params["start_theta"]),
                                 eps=params["eps"], duration=params["duration"], mode=params["mode"],
                                 gamma=params["gamma"], **_run_options(settings))
    except MjoscError as exc:
        return failed_row(params, str(exc))
    return record_row(params, record, settings)


_ROBOTS: dict = {}  # per process: (robot, preset, chassis, friction, mass) -> Robot


def _total_mass(model) -> float:
    return float(np.sum(model.body_mass[1:]))  # body 0 is the world


def _physics_robot(robot: str, preset: str, friction: float, mass: float, chassis):
    """The robot with these physics parameters, built once per process.

    Its compiled model takes them as a run's ``model_params`` would
    (:func:`mjosc.physics.robots.base.apply_model_params`): the wheels' sliding friction (the
    disk's tyre-floor pair included) and every body's mass and inertia scaled so that the
    total is ``mass`` (then ``mj_setConst``).  At the preset's own mass it is not scaled.
    """
    key = (robot, preset, chassis, friction, mass)
    if key not in _ROBOTS:
        import mujoco

        from mjosc.physics.robots import make_robot
        from mjosc.physics.robots.base import apply_model_params

        if len(_ROBOTS) >= 16:
            _ROBOTS.clear()
        made = make_robot(robot, preset=preset, **({"chassis": chassis} if chassis else {}))
        model = made.model
        params = {"friction": friction}
        scale = mass / _total_mass(model)
        if scale != 1.0:
            params["mass_scale"] = scale
        apply_model_params(lambda name: getattr(model, name), model, params)
        if scale != 1.0:
            mujoco.mj_setConst(model, mujoco.MjData(model))
        _ROBOTS[key] = made
    return _ROBOTS[key]


def flatten_metrics(metrics: dict) -> dict:
    """A run's metrics dict -> the table's metric columns."""
    out = {}
    for key in _METRIC_KEYS:
        value = metrics.get(key)
        if key in NESTED_METRICS:
            for sub in NESTED_METRICS[key]:
                out[f"{key}_{sub}"] = None if value is None else value[sub]
        elif key == "warnings":
            out[key] = ";".join(f"{name}={count}" for name, count in sorted((value or {}).items()))
        elif key == "interval_lengths":
            out[key] = ";".join(repr(float(length)) for length in (value or ()))
        else:
            out[key] = value
    return out


def failed_row(params: dict, reason: str) -> dict:
    row = dict.fromkeys(COLUMNS)
    row.update(params)
    row.update(warnings="", converged=0, failed=1, failure=reason.replace("\n", " "))
    return row


def record_row(params: dict, record, settings: dict) -> dict:
    """A MuJoCo run's row from its RunRecord."""
    row = dict(params)
    row.update(flatten_metrics(record.metrics))
    norms = np.linalg.norm(record.brockett, axis=-1)
    row["decay_rate"] = decay_rate(record.t, norms, params["eps"])
    warnings = record.metrics["warnings"]
    reason = record.failure or (f"MuJoCo warnings: {row['warnings']}" if warnings else "")
    row.update(converged=int(bool(record.metrics["converged"])), failed=int(bool(reason)), failure=reason)
    return row


def time_to_tolerance(t, position_error, heading_error, settings: dict):
    """The one definition (:mod:`mjosc.unicycle.tolerance`); None if the run ends outside the tolerances."""
    inside = tolerance.within_tolerance(position_error, heading_error, settings["tol_position"],
                                        settings["tol_heading"])
    value = tolerance.time_to_tolerance(np.asarray(t), np.asarray(inside)) if len(inside) else math.nan
    return None if math.isnan(value) else value


def decay_rate(t, norms, eps: float):
    """Least-squares slope of -ln|x| at the sampling instants j eps (see the module's table).

    |x| at an instant is the recorded value there, or (an output grid that does not fall on
    the instants, as a classical run's when eps does not divide the duration) interpolated
    between the two records around it.
    """
    t, norms = np.asarray(t, float), np.asarray(norms, float)
    instants = np.arange(0.0, t[-1] + 1e-9, eps)
    index = np.clip(np.searchsorted(t, instants - 1e-9), 0, len(t) - 1)
    on_grid = np.abs(t[index] - instants) < 1e-6
    values = np.where(on_grid, norms[index], np.interp(instants, t, norms))
    if not values.size or not math.isfinite(values[0]) or values[0] <= 0:
        return None
    keep = np.isfinite(values) & (values > _RELATIVE_FLOOR * values[0])
    if np.count_nonzero(keep) < 2:
        return None
    times = np.where(on_grid, t[index], instants)
    slope = np.polyfit(times[keep], -np.log(values[keep]), 1)[0]
    return float(slope)


# -- the table on disk -------------------------------------------------------------


def _format(value) -> str:
    if value is None:
        return ""
    if isinstance(value, (bool, np.bool_)):
        return str(int(value))
    if isinstance(value, (float, np.floating)):
        return repr(float(value)) if math.isfinite(value) else ""
    return str(value)


def _parse(column: str, text: str):
    if column in _TEXT_COLUMNS:
        return text
    if text == "":
        return None
    return int(text) if column in _INT_COLUMNS else float(text)


def format_rows(rows: list[dict]) -> str:
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    for row in rows:
        writer.writerow([_format(row.get(column)) for column in COLUMNS])
    return buffer.getvalue()


def read_results(path) -> list[dict]:
    """The complete rows of a results.csv (a torn last line is ignored)."""
    text = Path(path).read_text()
    lines = text.splitlines(keepends=True)
    if lines and not lines[-1].endswith("\n"):
        lines.pop()
    reader = csv.reader(lines)
    header = next(reader, None)
    if header is None:
        return []
    if tuple(header) != COLUMNS:
        raise MjoscError(f"{path} has other columns than this mjosc writes; move it away or use --fresh")
    rows = []
    for number, fields in enumerate(reader, start=2):
        if len(fields) != len(COLUMNS):
            raise MjoscError(f"{path} line {number} has {len(fields)} fields, not {len(COLUMNS)}; "
                             "the file was edited: use --fresh")
        rows.append({column: _parse(column, value) for column, value in zip(COLUMNS, fields)})
    return rows


def _write_table(path: Path, rows: list[dict]) -> None:
    with atomic_path(path) as tmp:
        with open(tmp, "w") as handle:
            handle.write(",".join(COLUMNS) + "\n" + format_rows(rows))
            handle.flush()
            os.fsync(handle.fileno())


def _append_chunk(path: Path, rows: list[dict]) -> None:
    """One write of whole lines, then flush and fsync; SIGINT/SIGTERM wait until it is on disk."""
    text = format_rows(rows)
    blocked = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT, signal.SIGTERM})
    try:
        with open(path, "a") as handle:
            handle.write(text)
            handle.flush()
            os.fsync(handle.fileno())
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, blocked)


# -- running, resuming ---------------------------------------------------------------


@dataclass
class SweepResult:
    """A finished sweep: its rows (run_index order), where they are, how many were computed now."""

    spec: SweepSpec
    out: Path
    rows: list
    computed: int
    reused: int
    figures: list


OUTPUT_NAMES = ("results.csv", "sweep.json", "summary.md")


def _first_difference(stored: dict, wanted: dict) -> str:
    for key in wanted:
        if stored.get(key) != wanted[key]:
            return f"{key}: {json.dumps(stored.get(key))} there, {json.dumps(wanted[key])} now"
    return "different file version"


def prepare_directory(spec: SweepSpec, out, *, fresh: bool = False) -> list[dict]:
    """Make ``out`` hold this sweep; returns the rows of complete chunks already done.

    Refuses (MjoscError) a directory holding another sweep's table or
    parameters.  Drops a torn last line and incomplete chunks, rewriting the
    table without them.
    """
    out = Path(out)
    results, stored_path = out / "results.csv", out / "sweep.json"
    if out.exists() and not out.is_dir():
        raise MjoscError(f"--out {out} is a file; give a directory")
    if fresh:
        for name in OUTPUT_NAMES:
            (out / name).unlink(missing_ok=True)
        for png in out.glob("*.png") if out.is_dir() else ():
            png.unlink()
    wanted = spec.to_dict()
    if stored_path.exists():
        try:
            stored = json.loads(stored_path.read_text())
        except json.JSONDecodeError:
            raise MjoscError(f"{stored_path} is not valid JSON; use --fresh to start over") from None
        if stored != wanted:
            raise MjoscError(f"{out} holds a sweep with other parameters ({_first_difference(stored, wanted)}); "
                             "use --fresh to start over or another --out")
    elif results.exists():
        raise MjoscError(f"{results} exists without sweep.json; use --fresh to start over or another --out")
    else:
        out.mkdir(parents=True, exist_ok=True)
        with atomic_path(stored_path) as tmp:
            tmp.write_text(json.dumps(wanted, indent=2) + "\n")
    if not results.exists():
        _write_table(results, [])
        return []
    text_complete = results.read_text().endswith("\n")
    rows = read_results(results)
    chunks: dict[int, dict] = {}
    for row in rows:
        chunks.setdefault(row["run_index"] // spec.chunk_size, {}).setdefault(row["run_index"], row)
    total = len(plan_runs(spec))
    kept = []
    for chunk, members in sorted(chunks.items()):
        size = min(spec.chunk_size, total - chunk * spec.chunk_size)
        if len(members) == size:
            kept.extend(members[index] for index in sorted(members))
    if len(kept) != len(rows) or not text_complete:
        _write_table(results, kept)
    return kept


def run_sweep(spec: SweepSpec, out, *, executor: str = "local", workers: int | None = None,
              address: str | None = None, fresh: bool = False, progress: bool = False,
              figures: bool = True) -> SweepResult:
    """Run (or resume) the sweep into ``out``; see the module docstring."""
    from mjosc.benchmark.executors import make_executor

    out = Path(out)
    runner = make_executor(executor, workers=workers, address=address)
    done = prepare_directory(spec, out, fresh=fresh)
    plan = plan_runs(spec)
    finished = {row["run_index"] // spec.chunk_size for row in done}
    size = spec.chunk_size
    pending = [plan[k:k + size] for k in range(0, len(plan), size) if k // size not in finished]
    settings = run_settings(spec)
    arguments = [(spec.robot, spec.preset, chunk, settings) for chunk in pending]
    results = out / "results.csv"
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=len(plan), initial=len(done), unit="run", desc="sweep", file=sys.stderr,
                   dynamic_ncols=True, leave=False)
    computed = 0
    try:
        for _, rows in runner.run(run_chunk, arguments):
            _append_chunk(results, rows)
            computed += len(rows)
            if bar is not None:
                bar.update(len(rows))
    finally:
        runner.close()
        if bar is not None:
            bar.close()
    rows = sorted(read_results(results), key=lambda row: row["run_index"])
    _write_table(results, rows)  # run_index order: a resumed sweep gives the same bytes
    written = []
    if figures:
        from mjosc.benchmark.sweep_figures import write_figures

        written = write_figures(spec, rows, out)
    write_summary(spec, rows, out / "summary.md", written)
    return SweepResult(spec=spec, out=out, rows=rows, computed=computed, reused=len(done), figures=written)


def saved_runs(out) -> int:
    """How many complete rows ``out/results.csv`` holds (for the interruption message)."""
    path = Path(out) / "results.csv"
    try:
        return len(read_results(path))
    except (OSError, MjoscError):
        return 0


# -- summary ---------------------------------------------------------------------------


def _median(values):
    values = [v for v in values if v is not None]
    return float(np.median(values)) if values else None


def _g(value, digits=3) -> str:
    return "-" if value is None else f"{value:.{digits}g}"


def group_rows(spec: SweepSpec, rows: list[dict]) -> dict:
    """Rows by parameter combination (mode, eps, gamma, friction, mass), in plan order."""
    groups: dict = {}
    for row in rows:
        key = tuple(row[name] for name in SWEPT)
        groups.setdefault(key, []).append(row)
    return groups


def write_summary(spec: SweepSpec, rows: list[dict], path: Path, figures: list) -> None:
    """summary.md: the sweep's parameters, then convergence per parameter combination."""
    total = len(rows)
    converged = sum(row["converged"] == 1 for row in rows)
    failed = sum(row["failed"] == 1 for row in rows)
    starts = spec.starts
    where = (f"{starts['count']} seeded starts (seed {starts['seed']}), radius {starts['radius'][0]:g}-"
             f"{starts['radius'][1]:g} m around the goal, heading uniform in (-pi, pi]"
             if starts["kind"] == "seeded" else
             f"grid x {starts['x'][0]:g}..{starts['x'][1]:g} ({starts['x'][2]}), y {starts['y'][0]:g}.."
             f"{starts['y'][1]:g} ({starts['y'][2]}), heading {starts['theta']:g} rad")
    lines = [
        f"# Sweep: {spec.robot}" + (f" ({spec.preset})" if spec.preset else ""), "",
        f"- starts: {where}; goal {tuple(spec.goal)}",
        f"- duration {spec.duration:g} s; modes {', '.join(spec.modes)}; eps {list(spec.eps)} s; "
        f"gamma {list(spec.gamma)} 1/s" + (f"; friction {list(spec.friction)}; mass {list(spec.mass)} kg"
                                          if spec.robot != "kinematic" else ""),
        f"- converged: final pose error within {spec.tol_position:g} m and {spec.tol_heading:g} rad"
        + (", no MuJoCo warning" if spec.robot != "kinematic" else ""),
        f"- runs {total}: converged {converged} ({100 * converged / max(total, 1):.1f} %), failed {failed}", "",
        "| mode | eps (s) | gamma (1/s) | friction | mass (kg) | runs | converged | failed "
        "| median time to tolerance (s) | median final position error (m) | median decay rate (1/s) |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for key, members in group_rows(spec, rows).items():
        n = len(members)
        ok = sum(row["converged"] == 1 for row in members)
        bad = sum(row["failed"] == 1 for row in members)
        lines.append(
            f"| {key[0]} | {_g(key[1])} | {_g(key[2])} | {_g(key[3])} | {_g(key[4])} | {n} | "
            f"{100 * ok / n:.1f} % | {bad} | {_g(_median(r['time_to_tolerance'] for r in members))} | "
            f"{_g(_median(r['final_pose_error_position'] for r in members))} | "
            f"{_g(_median(r['decay_rate'] for r in members))} |")
    if figures:
        lines += ["", "Figures: " + ", ".join(f"[{Path(f).name}]({Path(f).name})" for f in figures)]
    with atomic_path(path) as tmp:
        tmp.write_text("\n".join(lines) + "\n")
