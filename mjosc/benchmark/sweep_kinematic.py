"""Sweep rows of the ideal kinematic model: the unicycle in Brockett coordinates.

Each start pose becomes the Brockett state relative to the goal (heading
wrapped into (-pi, pi] relative to the goal, as ``mjosc run`` does) and is
simulated with :func:`mjosc.simulate` under the same oscillating feedback:
in sampled mode the exact closed form for all starts of a parameter
combination at once, in classical mode the ODE solver (``rtol``, ``atol``),
one start at a time.  A start whose simulation raises an MjoscError becomes a
failed row.
"""

from __future__ import annotations

import itertools

import numpy as np

from mjosc.errors import MjoscError

_POINTS_PER_INTERVAL = 40  # output grid of the trajectory: time to tolerance is resolved to eps / 39
#: A classical run's budget of ODE right-hand-side evaluations: a run that converges needs 5,000 to
#: 8,000 (20 s, eps 0.5 to 1); past this one its gains chatter on a switching set, and the row is failed.
CLASSICAL_MAX_EVALUATIONS = 100_000


def kinematic_rows(parameter_rows: list[dict], settings: dict) -> list[dict]:
    """Rows for a chunk of kinematic runs, in the chunk's order."""
    from mjosc.benchmark.sweep import failed_row, flatten_metrics

    by_run = {}
    key = lambda row: (row["mode"], row["eps"], row["gamma"], row["duration"])  # noqa: E731
    for (mode, eps, gamma, duration), members in itertools.groupby(parameter_rows, key=key):
        members = list(members)
        x0 = _brockett_starts(members, settings["goal"])
        try:
            results = _simulate(x0, mode, eps, gamma, duration, settings)
        except MjoscError:
            results = []
            for start in x0:  # one bad start must not fail the others
                try:
                    results.extend(_simulate(start[None], mode, eps, gamma, duration, settings))
                except MjoscError as exc:
                    results.append(exc)
        for params, result in zip(members, results):
            if isinstance(result, Exception):
                by_run[params["run_index"]] = failed_row(params, str(result))
                continue
            row = dict(params)
            metrics, extra = result
            row.update(flatten_metrics(metrics))
            row.update(extra)
            by_run[params["run_index"]] = row
    return [by_run[params["run_index"]] for params in parameter_rows]


def _brockett_starts(members, goal) -> np.ndarray:
    from mjosc.unicycle.coords import pose_to_brockett, to_goal_frame, wrap_angle

    poses = np.array([[row["start_x"], row["start_y"], row["start_theta"]] for row in members], float)
    local = to_goal_frame(poses, goal)
    local[:, 2] = wrap_angle(local[:, 2])
    return pose_to_brockett(local)


def _simulate(x0: np.ndarray, mode, eps, gamma, duration, settings) -> list:
    """(metrics, extra columns) per start of the batch x0 (B, 3)."""
    from mjosc.benchmark.sweep import _feedback
    from mjosc.theory.simulation import simulate

    feedback = _feedback(eps, gamma, mode, settings["branch"])
    if mode == "sampled":
        trajectories = [simulate(feedback.system, feedback, x0, duration, mode=mode,
                                 points_per_interval=_POINTS_PER_INTERVAL)]
    else:
        trajectories = [simulate(feedback.system, feedback, x, duration, mode=mode, rtol=settings["rtol"],
                                 atol=settings["atol"], points_per_interval=_POINTS_PER_INTERVAL,
                                 max_evaluations=CLASSICAL_MAX_EVALUATIONS) for x in x0]
    out = []
    for trajectory in trajectories:
        states = trajectory.x if trajectory.x.ndim == 3 else trajectory.x[None]
        out.extend(_metrics(trajectory.t, path, eps, settings) for path in states)
    return out


def _metrics(t: np.ndarray, path: np.ndarray, eps: float, settings: dict):
    from mjosc.benchmark.sweep import decay_rate, time_to_tolerance
    from mjosc.unicycle.coords import brockett_to_pose, wrap_angle

    finite = bool(np.all(np.isfinite(path)))
    pose = brockett_to_pose(path) if finite else np.full_like(path, np.nan)  # goal frame
    position = np.hypot(pose[:, 0], pose[:, 1])
    heading = np.abs(wrap_angle(pose[:, 2]))
    final_position, final_heading = float(position[-1]), float(heading[-1])
    metrics = {
        "final_pose_error": {"position": final_position, "heading": final_heading},
        "final_brockett_norm": float(np.linalg.norm(path[-1])),
        "warnings": {},
        "converged": bool(finite and final_position <= settings["tol_position"]
                          and final_heading <= settings["tol_heading"]),
    }
    extra = {
        "time_to_tolerance": time_to_tolerance(t, position, heading, settings) if finite else None,
        "decay_rate": decay_rate(t, np.linalg.norm(path, axis=-1), eps) if finite else None,
        "converged": int(metrics["converged"]),
        "failed": int(not finite),
        "failure": "" if finite else "the state became non-finite",
    }
    return metrics, extra
