"""Run several controllers from the same seeded starts and tabulate how they do.

:func:`compare` is what ``mjosc compare`` calls.  Its steps:

1. :func:`check_request` -- names, counts and options, before anything runs;
2. :func:`check_writable` -- the output directory takes a file;
3. :func:`run_all` -- every (controller, start) pair is one episode
   (:func:`mjosc.benchmark.episode.run_episode`), in ``spawn`` worker processes
   (no OpenGL context or torch thread pool is inherited);
4. :func:`mjosc.benchmark.results.summarize` -- success with its Wilson interval,
   interquartile means with bootstrap intervals (:mod:`mjosc.benchmark.statistics`);
5. :func:`write_outputs` -- ``results.csv``, ``summary.md``, the figures and the
   optional ``traces.npz``, replaced all together or not at all.

Episode i of every controller starts from ``env.reset(seed=seeds[i])`` with
``seeds = SeedSequence(seed).generate_state(starts)``, so all controllers see the
same starts, whatever the number of workers.  Success and time to tolerance follow
:mod:`mjosc.unicycle.tolerance`; the columns are listed in :mod:`mjosc.benchmark.results`.
"""

from __future__ import annotations

import io
import json
import multiprocessing
import os
import signal
import tempfile
import threading
import time
import traceback
from dataclasses import dataclass
from pathlib import Path

from mjosc.benchmark import figures, results
from mjosc.benchmark.episode import cached_controller, episode_metrics, resolved_gains, run_episode, start_seeds
from mjosc.benchmark.executors import stop_resource_tracker
from mjosc.errors import MjoscError

__all__ = ["compare", "Request", "check_request", "check_writable", "run_all", "write_outputs", "start_seeds",
           "run_episode", "COLUMNS"]

COLUMNS = results.COLUMNS


@dataclass
class Request:
    """A checked comparison: what to run and the environment's facts the report needs."""

    env_id: str
    controllers: list
    starts: int
    seed: int
    env_kwargs: dict
    controller_params: dict
    tol_position: float
    tol_heading: float
    hold_time: float
    timing: str
    is_mujoco: bool


def _controller_list(controllers) -> list[str]:
    names = [c.strip() for c in (controllers.split(",") if isinstance(controllers, str) else controllers)]
    if not names or any(not c for c in names):
        raise MjoscError("controllers must be a non-empty list of names, e.g. 'oscillating,polar'")
    if len(set(names)) != len(names):
        raise MjoscError(f"controllers listed twice: {','.join(names)}")
    return names


def _episode_length_options(env_id: str, env_kwargs: dict) -> dict:
    """``max_episode_steps`` also sets ``episode_steps`` of an env that ends its episodes itself (registered
    without a TimeLimit: mjosc/DiffDrive-v0, a length per preset), so that it lengthens them too."""
    import gymnasium

    ends_itself = gymnasium.spec(env_id).max_episode_steps is None
    if ends_itself and "max_episode_steps" in env_kwargs and "episode_steps" not in env_kwargs:
        return {**env_kwargs, "episode_steps": env_kwargs["max_episode_steps"]}
    return env_kwargs


def check_request(env_id, controllers, *, starts, seed, env_kwargs=None, controller_params=None) -> Request:
    """Check everything before an episode runs; unknown names, bad gains or env options fail here.

    ``env_kwargs["max_episode_steps"]`` bounds every env's episodes, also those of an env that ends them
    itself (mjosc/DiffDrive-v0: its ``episode_steps`` is set to the same, unless given).
    """
    import gymnasium

    import mjosc  # noqa: F401 - registers the ids
    from mjosc.checks import whole_number
    from mjosc.controllers import controller_class

    if env_id not in gymnasium.registry or not env_id.startswith("mjosc/"):
        valid = ", ".join(k for k in gymnasium.registry if k.startswith("mjosc/"))
        raise MjoscError(f"unknown environment {env_id!r}; choose one of {valid}")
    names = _controller_list(controllers)
    params = dict(controller_params or {})
    for name in params:
        if name not in names:
            raise MjoscError(f"gains given for {name!r}, which is not among the controllers {','.join(names)}")
    for name in names:
        controller_class(name)  # unknown names fail here, before any worker starts
        # build each once: bad gains, a missing PPO file or a missing extra fail before the workers start
        cached_controller(name, params.get(name, {}))
    starts = whole_number(starts, "starts", minimum=1)
    seed = whole_number(seed, "seed", minimum=0)
    env_kwargs = _episode_length_options(env_id, dict(env_kwargs or {}))
    probe = gymnasium.make(env_id, **env_kwargs).unwrapped  # bad env options fail here too
    timing = f"dt {probe.dt:g} s, eps {probe.eps:g} s, hold {probe.hold_time:g} s"
    is_mujoco = hasattr(probe, "robot")
    if is_mujoco:
        timing += f", preset {probe.preset}"
    request = Request(env_id, names, starts, seed, env_kwargs, params, probe.tol_position, probe.tol_heading,
                      probe.hold_time, timing, is_mujoco)
    probe.close()
    return request


def check_writable(out: Path) -> None:
    """Make ``out`` and write a probe file there, so a read-only target fails before the episodes run."""
    try:
        out.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=out):
            pass
    except OSError as exc:
        raise MjoscError(f"cannot write to the output directory {str(out)!r}: {exc.strerror or exc}") from None


def _watch_parent(parent: int) -> None:
    # a worker whose parent died (even by SIGKILL) exits instead of lingering, re-parented to PID 1
    while os.getppid() == parent:
        time.sleep(0.5)
    os._exit(1)


def _init_worker(parent: int) -> None:
    # Ctrl-C reaches the whole process group: the parent alone reports it and ends the workers
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    threading.Thread(target=_watch_parent, args=(parent,), daemon=True).start()


def _episode_task(task):
    key, env_id, name, seed, env_kwargs, params = task
    return key, run_episode(env_id, name, seed, env_kwargs=env_kwargs, controller_params=params)


def _run_in_pool(tasks, jobs: int, done: dict, tick) -> None:
    # children inherit an ignored SIGINT through exec, so a Ctrl-C while they import is silent too
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        pool = multiprocessing.get_context("spawn").Pool(jobs, initializer=_init_worker, initargs=(os.getpid(),))
    finally:
        signal.signal(signal.SIGINT, previous)
    try:
        for key, value in pool.imap_unordered(_episode_task, tasks):
            done[key] = value
            tick()
        pool.close()
        pool.join()
    except BaseException as exc:
        # a failed episode, Ctrl-C or SIGTERM: end the workers (running episodes included) and the
        # resource tracker, so no process outlives this one
        pool.terminate()
        pool.join()
        # the traceback's finished frames hold the pool: clear them so its semaphores are collected
        # (and unregistered) before the tracker stops, instead of being reported as leaked
        traceback.clear_frames(exc.__traceback__)
        del pool
        stop_resource_tracker()
        raise


def run_all(request: Request, *, jobs: int | None = None, progress: bool = True) -> dict:
    """Run every episode; return ``{(controller, start): (start_info, trace)}``.

    With jobs > 1 the episodes run in ``spawn`` workers; any exception or signal
    (KeyboardInterrupt, or what a SIGTERM handler raises) terminates the workers
    and the multiprocessing resource tracker before it propagates.
    """
    seeds = start_seeds(request.seed, request.starts)
    tasks = [((name, i), request.env_id, name, s, request.env_kwargs, request.controller_params.get(name, {}))
             for name in request.controllers for i, s in enumerate(seeds)]
    jobs = max(1, min(int(jobs or min(2, os.cpu_count() or 1)), len(tasks)))
    done: dict = {}
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=len(tasks), desc=f"compare {request.env_id}", unit="episode", leave=False)
    tick = bar.update if bar is not None else (lambda: None)
    try:
        if jobs == 1:
            for task in tasks:
                key, value = _episode_task(task)
                done[key] = value
                tick()
        else:
            _run_in_pool(tasks, jobs, done, tick)
    finally:
        if bar is not None:
            bar.close()
    return done


def _rows(request: Request, done: dict, gains: dict) -> list[dict]:
    shared = {"env_id": request.env_id, "env_options": json.dumps(request.env_kwargs, sort_keys=True),
              "seed": request.seed, "tol_position": request.tol_position, "tol_heading": request.tol_heading,
              "hold_time": request.hold_time, **results.versions()}
    seeds = start_seeds(request.seed, request.starts)
    rows = []
    for name in request.controllers:
        for i, reset_seed in enumerate(seeds):
            start, trace = done[(name, i)]
            pose = [float(p) for p in start["pose"]]
            metrics = episode_metrics(trace, tol_position=request.tol_position, tol_heading=request.tol_heading,
                                      hold_time=request.hold_time)
            rows.append({**shared, "controller": name, "gains": results.gains_json(gains[name]), "start": i,
                         "reset_seed": reset_seed, "x0": pose[0], "y0": pose[1], "theta0": pose[2], **metrics})
    return rows


def _tolerance_text(request: Request) -> str:
    return (f"success: position error √(x²+y²) ≤ {request.tol_position:g} m and heading error |wrap(θ)| ≤ "
            f"{request.tol_heading:g} rad at the end, held ≥ {request.hold_time:g} s")


def _summary_markdown(request: Request, rows, summary, gains, command, names: dict) -> str:
    text = io.StringIO()
    text.write(f"# Controller comparison on `{request.env_id}`\n\n")
    if command:
        text.write(f"Command: `{command}`\n\n")
    duration = rows[0]["duration"]
    text.write(f"{request.starts} starts from seed {request.seed}; each episode runs {duration:g} s ({request.timing}).\n"
               f"Tolerance, each checked on its own in the goal frame: position error sqrt(x^2 + y^2) <= "
               f"{request.tol_position:g} m, heading error abs(wrap(theta)) <= {request.tol_heading:g} rad.\n")
    if request.env_kwargs:
        text.write(f"Environment options: {json.dumps(request.env_kwargs, sort_keys=True)}.\n")
    versions = results.versions()
    text.write("Versions: " + ", ".join(f"{k.removesuffix('_version')} {v}" for k, v in versions.items()) + ".\n")
    text.write("\n" + results.summary_table(summary) + "\n\n")
    text.write(f"- success: within tolerance at the end of the episode and for at least the hold time "
               f"({request.hold_time:g} s) before it; interval: Wilson score, 95 %.\n"
               "- reached: within tolerance at least once (it may have left again).\n"
               "- time to tol.: the first time after which the pose stays within tolerance to the end, over the "
               "successful starts.\n"
               "- IQM: interquartile mean (mean of the middle 50 % of the starts) with a 95 % percentile bootstrap "
               "interval (2000 resamples, seeded); peaks: max over starts; saturated steps: mean fraction.\n\n")
    text.write("Controller gains:\n\n")
    for name in request.controllers:
        text.write(f"- `{name}`: {results.format_gains(gains[name])}\n")
    text.write("\n" + "\n\n".join(f"![{label}]({names[key]})" for key, label in
                                  (("error_plot", "errors against time"), ("paths_plot", "paths"),
                                   ("success_plot", "success rates"))) + "\n")
    return text.getvalue()


FILES = {"results": "results.csv", "summary": "summary.md", "error_plot": "error_vs_time.png",
         "paths_plot": "paths.png", "success_plot": "success.png", "traces": "traces.npz"}


def write_outputs(request: Request, out: Path, done: dict, *, command=None, traces: bool = False) -> dict:
    """Summarize the episodes and write every output file at once; return rows, summary and file paths."""
    gains = {name: resolved_gains(request.env_id, name, request.controller_params.get(name, {}), request.env_kwargs)
             for name in request.controllers}
    rows = _rows(request, done, gains)
    summary = results.summarize(rows, request.controllers, mujoco=request.is_mujoco)
    per_controller = {name: [done[(name, i)][1] for i in range(request.starts)] for name in request.controllers}
    preset = f", preset {request.env_kwargs['preset']}" if "preset" in request.env_kwargs else ""
    title = f"{request.env_id}{preset}: {request.starts} seeded starts (seed {request.seed}), {rows[0]['duration']:g} s"
    files = {key: out / name for key, name in FILES.items() if traces or key != "traces"}
    markdown = _summary_markdown(request, rows, summary, gains, command, FILES)
    writers = {
        files["results"]: lambda p: results.write_results_csv(rows, p),
        files["error_plot"]: lambda p: figures.plot_errors(per_controller, p, title=title,
                                                           tol_position=request.tol_position,
                                                           tol_heading=request.tol_heading),
        files["paths_plot"]: lambda p: figures.plot_paths(per_controller, p, title=title),
        files["success_plot"]: lambda p: figures.plot_success(summary, p, title=title, tolerance=_tolerance_text(request)),
        files["summary"]: lambda p: p.write_text(markdown),
    }
    if traces:
        writers[files["traces"]] = lambda p: results.write_traces(per_controller, p)
    results.write_all_or_nothing(writers)
    return {"rows": rows, "summary": summary, "files": files}


def compare(env_id: str, controllers, *, starts: int = 10, seed: int = 0, out, env_kwargs=None,
            controller_params=None, jobs: int | None = None, progress: bool = True, command: str | None = None,
            traces: bool = False) -> dict:
    """Run every controller from the same seeded starts; write results.csv, summary.md and the figures.

    ``controller_params`` maps a controller name to its keyword gains; ``traces=True``
    also writes ``traces.npz`` (per-step errors and commands).  Returns
    ``{"rows", "summary", "files"}``.  Output files appear only once every
    episode has finished, all replaced together.
    """
    request = check_request(env_id, controllers, starts=starts, seed=seed, env_kwargs=env_kwargs,
                            controller_params=controller_params)
    out = Path(out)
    check_writable(out)
    done = run_all(request, jobs=jobs, progress=progress)
    return write_outputs(request, out, done, command=command, traces=traces)

