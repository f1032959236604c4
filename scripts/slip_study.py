"""Where does the realistic robots' slip come from?  Soft-contact creep or jumping commands.

Drives each robot open loop with three command profiles, all within its limits
(speed box, rim speed, and for "smooth" also the acceleration limits), held
over the preset's command period:

* ``turn``: the steady limit turn (diff drive: v = 0.11 m/s, w = 1.375 rad/s,
  both wheels' rim speeds at 0.22 m/s or 0; disk: v = 1, w = 4);
* ``smooth``: v and w sinusoids within every limit;
* ``jump``: a new random (v, w) every second -- what eq. S1 does at each t_j.

and reports the contact-point slip (``robot.slip_arrays``) after the first
second: lateral rms and max, longitudinal rms (mm/s).  Rows are model variants:
today's realistic model (before the TurtleBot3 preset), the new preset, and
the new preset with one contact or servo setting changed.  A last column runs
the oscillating closed loop from (1, 1, 0.5) with gamma and eps fitted to the
limits (``choose_gamma_eps``), three intervals plus 2 s.

Usage: python scripts/slip_study.py [--out docs/slip_study.md]
"""

from __future__ import annotations

import argparse
import math
import sys

import mujoco
import numpy as np

from mjosc.physics.closed_loop import run_closed_loop
from mjosc.physics.robots import DiffDrive, RollingDisk
from mjosc.unicycle.limits import choose_gamma_eps

START = (1.0, 1.0, 0.5)
REALISTIC = DiffDrive.PRESET_TABLE["realistic"]
# The realistic diff drive before the TurtleBot3 preset: massless wheels on an unlimited stiff servo.
TODAY = dict(REALISTIC, kv=0.5, torque_limit=None, armature=0.0, chassis_mass=1.0, control_dt=0.01,
             wheel_speed_max=None, latency_periods=0)
DIFFDRIVE_VARIANTS = {
    "before (kv 0.5, no armature, no torque limit)": (TODAY, {}),
    "before + dt 1 ms": (dict(TODAY, timestep=1e-3), {}),
    "before + impratio 10": (TODAY, {"impratio": 10}),
    "before + noslip 10": (TODAY, {"noslip_iterations": 10}),
    "before + solref 0.005 (dt 1 ms)": (dict(TODAY, timestep=1e-3, solref=(0.005, 1.0)), {}),
    "before + torque limit 1.5": (dict(TODAY, torque_limit=1.5), {}),
    "TurtleBot3 preset": (REALISTIC, {}),
    "preset, armature 0.001": (dict(REALISTIC, armature=0.001), {}),
    "preset + dt 1 ms": (dict(REALISTIC, timestep=1e-3), {}),
    "preset + impratio 10": (REALISTIC, {"impratio": 10}),
    "preset + pyramidal cone": (REALISTIC, {"cone": int(mujoco.mjtCone.mjCONE_PYRAMIDAL)}),
    "preset + solref 0.005": (dict(REALISTIC, solref=(0.005, 1.0)), {}),
}
DISK = RollingDisk.PRESET_TABLE["realistic"]
# The realistic disk before the friction pair: 2 ms steps, friction rows as soft as the normal one.
DISK_BEFORE = dict(DISK, timestep=2e-3, slip_decay_steps=None)
DISK_VARIANTS = {
    "before (dt 2 ms, solref 0.02 1 for all rows)": (DISK_BEFORE, {}),
    "before + noslip 20": (DISK_BEFORE, {"noslip_iterations": 20}),
    "before + impratio 10": (DISK_BEFORE, {"impratio": 10}),
    "before + solref 0.005 1 (all rows)": (dict(DISK_BEFORE, solref=(0.005, 1.0)), {}),
    "before + deadbeat friction rows": (dict(DISK_BEFORE, slip_decay_steps=1.0), {}),
    "before + friction rows decaying in 0.6 steps": (dict(DISK_BEFORE, slip_decay_steps=0.6), {}),
    "before + dt 1 ms": (dict(DISK_BEFORE, timestep=1e-3), {}),
    "preset (dt 1 ms, deadbeat friction rows)": (DISK, {}),
    "preset, friction rows decaying in 2 steps": (dict(DISK, slip_decay_steps=2.0), {}),
    "preset, friction rows decaying in 0.7 steps": (dict(DISK, slip_decay_steps=0.7), {}),
    "preset + noslip 20": (DISK, {"noslip_iterations": 20}),
    "preset + impratio 10": (DISK, {"impratio": 10}),
    "preset + condim 4 (torsional friction)": (dict(DISK, condim=4), {}),
    "preset + condim 6 (rolling friction)": (dict(DISK, condim=6), {}),
    "preset + pyramidal cone (no solreffriction)": (DISK, {"cone": int(mujoco.mjtCone.mjCONE_PYRAMIDAL)}),
}


def jump_profile(v_max: float, w_max: float):
    """Random within-limit command jumps, a new (v, w) each second (seeded by the second)."""
    cache = {}

    def jump(t):
        k = int(t)
        if k not in cache:
            rng = np.random.default_rng(k)
            cache[k] = (rng.uniform(-v_max, v_max), rng.uniform(-w_max, w_max))
        return cache[k]

    return jump


def diffdrive_profiles():
    return {
        "turn": lambda t: (0.11, 1.375),
        "smooth": lambda t: (0.06 + 0.06 * math.sin(0.7 * t), 1.2 * math.sin(0.9 * t)),
        "jump": jump_profile(0.12, 1.2),  # rim <= 0.216 m/s
    }


def disk_profiles():
    return {
        "turn": lambda t: (1.0, 4.0),
        "smooth": lambda t: (0.5 + 0.5 * math.sin(0.7 * t), 3.0 * math.sin(0.9 * t)),
        "jump": jump_profile(1.0, 4.0),
    }


def variant_robot(cls, params, options):
    return cls.variant("realistic", params, **options)


def open_loop_slip(robot, profile, duration=12.0):
    """(lateral rms, lateral max, longitudinal rms) in m/s after the first second."""
    model, data = robot.model, robot.make_data()
    v0, w0 = profile(0.0)
    robot.set_pose(data, (0.0, 0.0, 0.0), v=v0, w=w0)
    hold = max(1, int(round(robot.control_dt / robot.timestep)))
    rows = []
    for k in range(0, int(round(duration / robot.timestep)), hold):
        robot.command(data, *profile(k * robot.timestep))
        for _ in range(hold):
            mujoco.mj_step(model, data)
            rows.append(data.sensordata.copy())
    lateral, longitudinal = robot.slip_arrays(np.array(rows))
    skip = int(round(1.0 / robot.timestep))
    lateral, longitudinal = lateral[skip:], np.asarray(longitudinal)[skip:]
    return (math.sqrt(np.mean(lateral**2)), float(np.max(np.abs(lateral))), math.sqrt(np.mean(longitudinal**2)))


def closed_loop_slip(robot):
    """(lateral slip rms, converged, interval prediction error max) of the fitted closed loop."""
    choice = choose_gamma_eps(START, v_max=robot.v_max, w_max=robot.w_max)
    eps = round(choice.eps / robot.timestep) * robot.timestep
    run = run_closed_loop(robot, start=START, eps=eps, gamma=choice.gamma, duration=3 * eps + 2)
    m = run.metrics
    return m["lateral_slip_rms"], m["converged"], m["interval_prediction_error_max"]


def table(variants, cls, profiles, prediction=False) -> list[str]:
    """Markdown rows; ``prediction`` adds the closed loop's interval prediction error max (cm)."""
    last = " | closed loop: lateral rms (converged)" + (", prediction error max (cm)" if prediction else "")
    lines = ["| model | " + " | ".join(f"{p}: lateral rms / max, longit. rms" for p in profiles) + last + " |",
             "|---|" + "---|" * (len(profiles) + 1)]
    for name, (params, options) in variants.items():
        robot = variant_robot(cls, params, options)
        cells = []
        for profile in profiles.values():
            rms, peak, lon = open_loop_slip(robot, profile)
            cells.append(f"{1e3 * rms:.2f} / {1e3 * peak:.1f}, {1e3 * lon:.2f}")
        slip, converged, error = closed_loop_slip(robot)
        cells.append(f"{1e3 * slip:.2f} ({'yes' if converged else 'no'})" + (f", {1e2 * error:.2f}" if prediction else ""))
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
        print(lines[-1], file=sys.stderr, flush=True)
    return lines


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", help="write the markdown tables here (default: stdout)")
    parser.add_argument("--robot", choices=("diffdrive", "disk", "both"), default="both",
                        help="which robot's table to print (default: both)")
    args = parser.parse_args(argv)
    lines = ["Slip in mm/s (mujoco " + mujoco.__version__ + ", `python scripts/slip_study.py`)."]
    if args.robot in ("diffdrive", "both"):
        lines += ["", "Differential drive:", ""] + table(DIFFDRIVE_VARIANTS, DiffDrive, diffdrive_profiles())
    if args.robot in ("disk", "both"):
        lines += ["", "Rolling disk (closed loop: also its interval prediction error max, cm):", ""]
        lines += table(DISK_VARIANTS, RollingDisk, disk_profiles(), prediction=True)
    text = "\n".join(lines) + "\n"
    if args.out:
        with open(args.out, "w") as handle:
            handle.write(text)
    else:
        sys.stdout.write(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
