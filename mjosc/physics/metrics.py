"""The run metrics of ``mjosc run`` (its JSON): pose error, deviation from the twin, prediction, slip, saturation,
time to tolerance, commanded peaks and accelerations.

The keys and their order are :data:`METRIC_KEYS` (the one list: the JSON, the
record and the tables follow it).

* ``time_to_tolerance``: the first record time after which the position error
  <= tol_position and the heading error <= tol_heading (each on its own) hold
  until the end (:mod:`mjosc.unicycle.tolerance`); None if the run ends outside;
* ``predicted_time``: the same on the kinematic twin (the time-scaled prediction);
* ``peak_v``, ``peak_w``, ``peak_wheel_speed``: the largest commanded |v|, |w| and
  |v| + (track / 2) |w| (the faster wheel's rim speed; |v| for the disk);
* ``peak_dv_dt``, ``peak_dw_dt``: the largest commanded accelerations, as
  differences between consecutive commands over the time between them,
  starting from the robot's initial (v, w) one control period before the first
  (rest for the limit-aware loop; eq. S1 and the car start rolling with the
  t = 0 command);
* ``interval_lengths``: the sampling intervals the run started (s).
"""

from __future__ import annotations

import math

import numpy as np

from mjosc.unicycle import tolerance

__all__ = ["METRIC_KEYS", "finite_or_none", "run_metrics", "drive_metrics"]

METRIC_KEYS = (
    "final_pose_error",
    "final_brockett_norm",
    "max_deviation",
    "interval_prediction_error_max",
    "interval_prediction_error_rms",
    "lateral_slip_rms",
    "lateral_slip_max",
    "longitudinal_slip_rms",
    "saturation_fraction",
    "time_to_tolerance",
    "predicted_time",
    "peak_v",
    "peak_w",
    "peak_wheel_speed",
    "peak_dv_dt",
    "peak_dw_dt",
    "interval_lengths",
    "warnings",
    "converged",
)


def finite_or_none(value):
    """A float for the JSON, None for NaN or inf."""
    value = float(value)
    return value if math.isfinite(value) else None


def _segment_metrics(lateral, longitudinal, seg_steps, saturated) -> dict:
    """Slip and saturation, time-weighted over the segments (each measured at its start)."""
    if not len(seg_steps):
        return {"lateral_slip_rms": None, "lateral_slip_max": None, "longitudinal_slip_rms": None,
                "saturation_fraction": 0.0}
    weights = seg_steps / seg_steps.sum()
    lon_sq = np.mean(np.asarray(longitudinal).reshape(len(weights), -1) ** 2, axis=1)  # mean over wheels
    return {
        "lateral_slip_rms": finite_or_none(np.sqrt(np.sum(weights * lateral**2))),
        "lateral_slip_max": finite_or_none(np.max(np.abs(lateral))),
        "longitudinal_slip_rms": finite_or_none(np.sqrt(np.sum(weights * lon_sq))),
        "saturation_fraction": finite_or_none(np.sum(weights * saturated)),
    }


def _time_to_tolerance(t, pose, goal, tol_position, tol_heading):
    return finite_or_none(tolerance.pose_time_to_tolerance(t, pose, goal, tol_position, tol_heading))


def drive_metrics(*, t, pose, twin_pose, goal, command_t, command_v, command_w, period: float, track,
                  interval_lengths, tol_position: float, tol_heading: float, initial=(0.0, 0.0)) -> dict:
    """Time to tolerance (measured and predicted), commanded peaks and accelerations, interval lengths.

    t, pose, twin_pose (R, 3): the records (world frame); command_t, command_v,
    command_w: every command the controller gave and when (P,); period: the
    control period; initial: the (v, w) the robot was placed with, taken as the
    command one period before the first (default rest); track: the wheels'
    distance (None: no wheels, the rim speed is |v|).
    """
    command_v, command_w = np.asarray(command_v, float), np.asarray(command_w, float)
    times = np.concatenate([[command_t[0] - period], command_t]) if len(command_t) else np.zeros(1)
    gaps = np.diff(times)
    dv, dw = (np.abs(np.diff(np.concatenate([[float(c0)], c]))) / gaps
              for c0, c in zip(initial, (command_v, command_w)))
    half_track = 0.0 if track is None else 0.5 * float(track)

    def peak(values):
        return finite_or_none(np.max(np.abs(values))) if len(values) else None

    return {
        "time_to_tolerance": _time_to_tolerance(t, pose, goal, tol_position, tol_heading),
        "predicted_time": _time_to_tolerance(t, twin_pose, goal, tol_position, tol_heading),
        "peak_v": peak(command_v), "peak_w": peak(command_w),
        "peak_wheel_speed": peak(np.abs(command_v) + half_track * np.abs(command_w)),
        "peak_dv_dt": peak(dv), "peak_dw_dt": peak(dw),
        "interval_lengths": [float(length) for length in interval_lengths],
    }


def run_metrics(*, final_pose, goal, final_x, pose, twin_pose, prediction_errors, lateral, longitudinal,
                seg_steps, saturated, warnings: dict, failed: bool, tol_position: float, tol_heading: float,
                drive: dict) -> dict:
    """The metrics in the order of METRIC_KEYS.

    final_pose: (x, y) world and the goal-frame heading; final_x: its Brockett state;
    pose, twin_pose (R, 3): the records; prediction_errors (n,); lateral, longitudinal,
    seg_steps, saturated: per segment; drive: :func:`drive_metrics`; ``converged`` needs the pose within the tolerances,
    no MuJoCo warning, no failure and a finite state.
    """
    px, py, heading = final_pose
    finite = math.isfinite(px + py + heading)
    if not finite:
        warnings = {**warnings, "nonfinite_state": 1}
    position_error = math.hypot(px - goal[0], py - goal[1])
    heading_error = abs(math.remainder(heading, 2 * math.pi)) if finite else math.nan
    deviation = pose - twin_pose
    errors = prediction_errors
    metrics = {
        "final_pose_error": {"position": finite_or_none(position_error), "heading": finite_or_none(heading_error)},
        "final_brockett_norm": finite_or_none(np.linalg.norm(final_x)),
        "max_deviation": {
            "position": finite_or_none(np.max(np.hypot(deviation[:, 0], deviation[:, 1]))),
            "heading": finite_or_none(np.max(np.abs(deviation[:, 2]))),
        },
        "interval_prediction_error_max": finite_or_none(errors.max()) if errors.size else None,
        "interval_prediction_error_rms": finite_or_none(np.sqrt(np.mean(errors**2))) if errors.size else None,
        **_segment_metrics(lateral, longitudinal, seg_steps, saturated),
        "warnings": warnings,
    }
    metrics.update(drive)
    metrics["converged"] = bool(not failed and finite and not warnings
                                and position_error <= tol_position and heading_error <= tol_heading)
    return {key: metrics[key] for key in METRIC_KEYS}
