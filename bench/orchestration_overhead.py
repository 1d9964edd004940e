"""Prefect orchestration overhead vs object compute: which task granularity keeps it <= 5 %.

Measures, on this machine:

1. Prefect's cost per task on the thread runner and on the Dask runner (LocalCluster of
   worker processes): the median over repeats of the wall time of N trivial tasks
   (submit + wait for all), after a warm-up that excludes one-off costs (cluster start,
   importing Prefect on the workers), which are reported separately.
   * thread runner: cost per task = wall / N (tasks are orchestrated by the one flow process);
   * Dask runner: cost per task in worker-seconds = wall x n_workers / N (conservative:
     it charges every worker for the whole wall time), and, under CPU load, from N tasks
     that each burn ``--busy-s`` of CPU: (wall - N busy / n_workers) x n_workers / N.
2. The compute time of one representative object task: the semianalytic propagator
   (``leonid_core.dynamics.propagator.propagate``) for 21 Monte Carlo cases (drag scale 0.8-1.2)
   of a 480 x 620 km, 51.5 deg orbit, C_B = 0.033 m^2/kg, F10.7 = 180, Ap = 4, 365 days --
   all cases batched in one call, as the propagate stage does.

It then prints the overhead fraction ``o / (o + k c)`` for k = 1, 2, 5, 10 objects per task
and the smallest k that keeps it <= 5 %.

    python bench/orchestration_overhead.py            # ~2 minutes on a 2-core box
    python bench/orchestration_overhead.py --quick    # fewer tasks and repeats
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import sys
import time

# settings before Prefect is imported
sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
from flows import runtime

runtime.configure_prefect_env(quiet=True)

from prefect import flow, task
from prefect.cache_policies import NO_CACHE


@task(persist_result=False, cache_policy=NO_CACHE)
def trivial(i: int) -> int:
    return i


@task(persist_result=False, cache_policy=NO_CACHE)
def busy(seconds: float) -> float:
    """Burn ``seconds`` of CPU (a CPU-bound stand-in with a known cost)."""
    t_end = time.process_time() + seconds
    x = 0.0
    while time.process_time() < t_end:
        x += 1.0
    return x


def _time_batch(fn, args) -> float:
    t0 = time.perf_counter()
    futures = [fn.submit(a) for a in args]
    for f in futures:
        f.result()
    return time.perf_counter() - t0


@flow(name="bench-orchestration")
def bench_flow(n_tasks: int, repeats: int, n_busy: int, busy_s: float) -> dict:
    t0 = time.perf_counter()
    _time_batch(trivial, range(4))  # warm-up: cluster start, imports on the workers
    warm = time.perf_counter() - t0
    trivial_walls = [_time_batch(trivial, range(n_tasks)) for _ in range(repeats)]
    busy_walls = [_time_batch(busy, [busy_s] * n_busy) for _ in range(repeats)] if n_busy else []
    return {"warmup_s": warm, "trivial_walls_s": trivial_walls, "busy_walls_s": busy_walls}


def _object_case(daily_steps: bool):
    import numpy as np

    from leonid_core.dynamics.propagator import MeanElements
    from leonid_core.spaceweather.source import ConstantSpaceWeather

    el = MeanElements.from_perigee_apogee(480.0, 620.0, 51.5)
    sw = ConstantSpaceWeather(180.0, 4.0, max_step_days=1.0 if daily_steps else 30.0)
    return el, sw, np.linspace(0.8, 1.2, 21)


def run_object_task(daily_steps: bool = False) -> None:
    """One representative object task: 21 batched cases over 365 days (module docstring)."""
    from leonid_core.dynamics.propagator import propagate

    el, sw, scale = _object_case(daily_steps)
    propagate(el, 58849.0, 0.033, sw, scale=scale, max_days=365.0)


@task(persist_result=False, cache_policy=NO_CACHE)
def object_batch(n_objects: int, daily_steps: bool) -> float:
    """Run ``n_objects`` object tasks; return the compute seconds spent inside them."""
    t0 = time.perf_counter()
    for _ in range(n_objects):
        run_object_task(daily_steps)
    return time.perf_counter() - t0


@flow(name="bench-granularity")
def granularity_flow(n_objects: int, per_task: list[int], daily_steps: bool) -> dict:
    object_batch.submit(1, daily_steps).result()  # warm-up: cluster start, imports
    walls = {}
    for k in per_task:
        sizes = [k] * (n_objects // k) + ([n_objects % k] if n_objects % k else [])
        t0 = time.perf_counter()
        compute = sum(f.result() for f in [object_batch.submit(n, daily_steps) for n in sizes])
        walls[k] = (time.perf_counter() - t0, compute)
    return walls


def object_compute_seconds(repeats: int, daily_steps: bool) -> float:
    """Median wall time of one representative object task in this process."""
    try:
        import leonid_core.dynamics.propagator  # noqa: F401
    except ImportError as exc:  # pragma: no cover - propagator not available
        raise SystemExit(f"the propagator is needed for the object-task timing: {exc}")
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        run_object_task(daily_steps)
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="fewer tasks and repeats")
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1,
                    help="Dask worker processes (default: CPU count)")
    ap.add_argument("--busy-s", type=float, default=0.3, help="CPU seconds per loaded task")
    args = ap.parse_args(argv)
    repeats = 2 if args.quick else 3
    n_thread = 60 if args.quick else 200
    n_dask = 20 if args.quick else 40
    n_busy = 10 if args.quick else 20

    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"machine: {os.cpu_count()} CPUs, 1-min load average {load:.2f} before the run "
          "(other processes inflate every number below); "
          f"Dask LocalCluster: {args.workers} worker processes x 1 thread")
    c_obj = object_compute_seconds(repeats, daily_steps=False)
    c_daily = object_compute_seconds(repeats, daily_steps=True)
    print("object task = propagate 21 batched cases x 365 days, 480 x 620 km, C_B 0.033, "
          "F10.7=180, Ap=4:")
    print(f"  steps <= 30 d (constant drivers)   c = {c_obj:.3f} s  (median of {repeats})")
    print(f"  steps <= 1 d (daily-driver cost)   c = {c_daily:.3f} s")

    with runtime.prefect_api() as url:
        print(f"Prefect API: {url}")
        t0 = time.perf_counter()
        thr = bench_flow.with_options(task_runner=runtime.make_task_runner("thread"))(
            n_thread, repeats, 0, 0.0)
        thr_flow_s = time.perf_counter() - t0
        t0 = time.perf_counter()
        dsk = bench_flow.with_options(task_runner=runtime.make_task_runner(
            "dask", n_workers=args.workers, dashboard_address=None))(n_dask, repeats, n_busy, args.busy_s)
        dsk_flow_s = time.perf_counter() - t0
        per_task = [1, 2, 5, 10]
        n_val = 20 if args.quick else 60
        val = granularity_flow.with_options(task_runner=runtime.make_task_runner(
            "dask", n_workers=args.workers, dashboard_address=None))(n_val, per_task, False)

    o_thread = statistics.median(thr["trivial_walls_s"]) / n_thread
    dask_wall = statistics.median(dsk["trivial_walls_s"]) / n_dask
    o_dask = dask_wall * args.workers
    ideal = n_busy * args.busy_s / args.workers
    busy_wall = statistics.median(dsk["busy_walls_s"])
    o_dask_loaded = max(busy_wall - ideal, 0.0) * args.workers / n_busy

    print()
    print(f"Prefect cost per task (median of {repeats} repeats)")
    print(f"  thread runner : {1e3 * o_thread:7.1f} ms/task   ({n_thread} trivial tasks; "
          f"flow incl. start {thr_flow_s:.1f} s)")
    print(f"  dask runner   : {1e3 * dask_wall:7.1f} ms/task wall = {1e3 * o_dask:.0f} ms worker-time/task "
          f"({n_dask} trivial tasks)")
    print(f"  dask, loaded  : {1e3 * o_dask_loaded:7.1f} ms worker-time/task  ({n_busy} tasks x "
          f"{args.busy_s:g} CPU-s: wall {busy_wall:.2f} s vs ideal {ideal:.2f} s)")
    print(f"  dask one-off  : cluster start + worker warm-up {dsk['warmup_s']:.1f} s; "
          f"flow total {dsk_flow_s:.1f} s")

    o_dask_worst = max(o_dask, o_dask_loaded)
    for label, c in (("steps <= 30 d", c_obj), ("daily steps", c_daily)):
        print()
        print(f"model: overhead fraction o / (o + k c), c = {c:.3f} s per object ({label}); "
              f"dask o = {1e3 * o_dask_worst:.0f} ms (the larger of trivial/loaded)")
        print("  objects/task   thread    dask")
        best = {}
        for k in per_task:
            ft = o_thread / (o_thread + k * c)
            fd = o_dask_worst / (o_dask_worst + k * c)
            print(f"  {k:12d}  {100 * ft:6.2f} %  {100 * fd:6.2f} %")
            for name, f in (("thread", ft), ("dask", fd)):
                if f <= 0.05 and name not in best:
                    best[name] = k
        for name, o in (("thread", o_thread), ("dask", o_dask_worst)):
            k_min = max(1, math.ceil(o * 0.95 / (0.05 * c)))
            chosen = best.get(name)
            print(f"  {name:6s}: <= 5 % needs >= {k_min} object(s) per task"
                  + (f"; of 1/2/5/10 the smallest is {chosen}" if chosen else
                     "; none of 1/2/5/10 suffices"))

    print()
    print(f"measured on Dask: {n_val} real object tasks (steps <= 30 d) in tasks of k objects;")
    print(f"  overhead = 1 - (compute inside tasks) / (wall x {args.workers} workers); "
          "'vs solo' also charges the slowdown of compute under contention")
    print("  objects/task  tasks    wall   compute-in-tasks  overhead  vs solo")
    for k in per_task:
        wall, compute = val[k] if k in val else val[str(k)]
        n_tasks = -(-n_val // k)
        frac = 1.0 - compute / (wall * args.workers)
        frac_solo = 1.0 - (n_val * c_obj) / (wall * args.workers)
        print(f"  {k:12d}  {n_tasks:5d}  {wall:6.2f} s  {compute:9.2f} s  {100 * frac:9.1f} %"
              f"  {100 * frac_solo:6.1f} %")
    print("  (k also bounds parallelism: keep >= 2-3 tasks per worker per stage)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
