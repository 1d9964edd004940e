"""Cost per object of a cold historical backtest: where the time goes, and before/after ratios.

    python bench/cost_per_object.py --histories DIR --n-objects 30 --cases 20 [--profile]
        [--baseline GIT-REV] [--repeats N]

* Measure: ``leonid backtest --scenario historical --dispersion 0.25 --cases N --no-figures
  --no-prefect`` on the first ``--n-objects`` objects of DIR (sorted NORAD ids), in a fresh
  subprocess with an EMPTY artefact store (cold: every stage computed; the fixed overhead of
  imports and the space-weather/MSFC parse included). CPU seconds = user + system of the
  subprocess and its children (``resource.RUSAGE_CHILDREN``); per object = total / objects.
* ``--baseline REV``: the same command on a checkout of REV (``git worktree``, its code on
  PYTHONPATH), run one after the other; prints both side by side with the ratio, and the
  result change: median |Δ predicted epoch| over every object × case and Δ median CRPS [days].
  ``--repeats N``: N cold runs per tree, interleaved (new, baseline, new, ...), so both see the
  same machine load; the medians are compared.
* ``--profile``: cProfile of the same run in-process (``--no-prefect`` path), self time
  grouped into ingest, C_B pairs, SGP4 sampling, NRLMSISE-00, propagation steps, scoring,
  Parquet/JSON I/O and the rest (imports, pandas, orchestration).

Numbers in README/bench README come from this script (machine and date printed).
"""

from __future__ import annotations

import argparse
import cProfile
import datetime as dt
import json
import os
import platform
import pstats
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pandas as pd

REPO = Path(__file__).resolve().parents[1]
#: ``leonid backtest``'s exit status when some objects were excluded (flows.commands._exit)
EXIT_EXCLUDED = 4

#: profile categories: (label, predicate on (file, function name)); the first match wins
CATEGORIES = [
    ("NRLMSISE-00 calls", lambda f, n: "pymsis" in f or "msis" in n.lower()),
    ("SGP4 sampling", lambda f, n: "/sgp4/" in f or "sgp4" in n.lower()),
    ("propagation steps", lambda f, n: "/dynamics/" in f),
    ("C_B pairs and filter", lambda f, n: "/drag/" in f),
    ("ingest (TLE parsing)", lambda f, n: "/elements/" in f or "tle_store" in f),
    ("scoring", lambda f, n: "/backtest/report" in f or "/backtest/scoring" in f or "scipy" in f),
    ("space weather / MSFC tables", lambda f, n: "/spaceweather/" in f or "msfc" in f),
    ("Parquet/JSON artefact I/O", lambda f, n: "pyarrow" in f or "/store/" in f or "json" in f),
    ("numba compilation/dispatch", lambda f, n: "numba" in f or "llvmlite" in f),
    ("pandas/numpy glue", lambda f, n: "/pandas/" in f or "/numpy/" in f),
]


def subset(histories: Path, n: int, dst: Path) -> list[int]:
    idx = pd.read_csv(histories / "index.csv").sort_values("norad_id")
    idx = idx.head(n)
    (dst / "histories").mkdir(parents=True)
    idx.to_csv(dst / "index.csv", index=False)
    for nid in idx["norad_id"]:
        for f in (histories / "histories").glob(f"{nid}.*"):
            shutil.copy(f, dst / "histories")
    return [int(x) for x in idx["norad_id"]]


def backtest_argv(hist: Path, cases: int, art: Path, out: Path) -> list[str]:
    return ["backtest", "--histories", str(hist), "--scenario", "historical", "--dispersion", "0.25",
            "--cases", str(cases), "--no-figures", "--no-prefect", "--artefacts", str(art), "--out", str(out),
            "--json"]


def measure(code_root: Path, hist: Path, cases: int, work: Path, label: str) -> dict:
    """One cold run in a subprocess with ``code_root`` first on the path; CPU and wall seconds."""
    art, out = work / f"art-{label}", work / f"out-{label}"
    env = {**os.environ, "PYTHONPATH": str(code_root), "LEONID_ARTEFACTS": str(art)}
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    p = subprocess.run([sys.executable, "-c", "import sys; from flows.cli import main; sys.exit(main(sys.argv[1:]))",
                        *backtest_argv(hist, cases, art, out)], cwd=code_root, env=env,
                       capture_output=True, text=True, check=False)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if p.returncode not in (0, EXIT_EXCLUDED):  # 4: some objects excluded (listed), the rest scored
        raise SystemExit(f"{label}: backtest failed ({p.returncode}):\n{p.stderr[-4000:]}")
    summary = json.loads((out / "summary.json").read_text())
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    n = int(summary["n_objects"])
    return {"label": label, "cpu_s": cpu, "wall_s": wall, "n_objects": n, "cpu_s_per_object": cpu / max(n, 1),
            "median_crps_days": summary["median_crps_days"], "predictions": out / "predictions.parquet",
            "stages": summary["stages"]}


def profile(hist: Path, cases: int, work: Path, top: int) -> None:
    from flows.backtest_impl import backtest
    from flows.runtime import DirectExecutor

    prof = cProfile.Profile()
    t0 = time.process_time()
    prof.enable()
    s = backtest(DirectExecutor(), histories=str(hist), scenarios=["historical"], dispersions=[0.25], cases=cases,
                 artefacts=str(work / "art-profile"), out=str(work / "out-profile"), figures=False)
    prof.disable()
    cpu = time.process_time() - t0
    stats = pstats.Stats(prof)
    totals: dict[str, float] = {}
    for (file, _line, name), (_cc, _nc, tt, _ct, _callers) in stats.stats.items():
        label = next((lab for lab, pred in CATEGORIES if pred(file, name)), "other (Python, imports, orchestration)")
        totals[label] = totals.get(label, 0.0) + tt
    whole = sum(totals.values())
    print(f"profile (in-process, cProfile self time): {s['n_objects']} objects x {cases + 1} cases, "
          f"{cpu:.1f} CPU s in the run ({cpu / max(s['n_objects'], 1):.2f} per object, profiler overhead included)")
    for label, t in sorted(totals.items(), key=lambda kv: -kv[1]):
        print(f"  {label:<40} {t:7.2f} s  {100 * t / whole:5.1f} %")
    stage_s = {}
    for stage in ("ingest", "cb", "propagate", "score"):
        for meta in (work / "art-profile" / stage).glob("*/meta.json"):
            stage_s[stage] = stage_s.get(stage, 0.0) + float(json.loads(meta.read_text()).get("compute_seconds", 0.0))
    print("  compute seconds recorded per stage (wall, inside the steps): "
          + ", ".join(f"{k} {v:.1f}" for k, v in stage_s.items()))
    print(f"top {top} functions by self time:")
    stats.sort_stats("tottime").print_stats(top)


def median_run(runs: list[dict]) -> dict:
    """The run with the median CPU seconds (its predictions are the compared ones; every
    repeat of one tree gives the same predictions), with the medians of CPU and wall."""
    import statistics

    ranked = sorted(runs, key=lambda m: m["cpu_s"])
    out = dict(ranked[(len(ranked) - 1) // 2])
    for k in ("cpu_s", "wall_s", "cpu_s_per_object"):
        out[k] = statistics.median(m[k] for m in runs)
    return out


def compare(new: dict, old: dict) -> None:
    print(f"{'(medians)':<28} {'baseline':>12} {'this tree':>12} {'ratio':>8}")
    for k, fmt in (("cpu_s", "{:.1f}"), ("wall_s", "{:.1f}"), ("cpu_s_per_object", "{:.2f}")):
        print(f"{k:<28} {fmt.format(old[k]):>12} {fmt.format(new[k]):>12} {old[k] / new[k]:>7.2f}x")
    a = pd.read_parquet(old["predictions"]).set_index(["norad_id", "case"])["predicted_epoch"]
    b = pd.read_parquet(new["predictions"]).set_index(["norad_id", "case"])["predicted_epoch"]
    both = pd.concat([a.rename("old"), b.rename("new")], axis=1).dropna()
    d = (pd.to_datetime(both["new"]) - pd.to_datetime(both["old"])).abs().dt.total_seconds() / 86400.0
    print(f"result change over {len(both)} object x case predictions: median |dt| {d.median():.3f} d, "
          f"p90 {d.quantile(0.9):.3f} d, max {d.max():.3f} d; median CRPS {old['median_crps_days']:.2f} -> "
          f"{new['median_crps_days']:.2f} d (delta {new['median_crps_days'] - old['median_crps_days']:+.3f} d)")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--histories", type=Path, default=REPO / "leonid_core" / "data" / "sample_histories")
    ap.add_argument("--n-objects", type=int, default=30)
    ap.add_argument("--cases", type=int, default=20, help="dispersed cases (plus the nominal one)")
    ap.add_argument("--baseline", default=None, metavar="REV", help="git revision to compare against")
    ap.add_argument("--repeats", type=int, default=1,
                    help="cold runs per tree (interleaved with the baseline's); the median is reported")
    ap.add_argument("--profile", action="store_true", help="cProfile breakdown instead of the timed run")
    ap.add_argument("--top", type=int, default=25)
    args = ap.parse_args()
    print(f"machine: {platform.node()} {platform.machine()}, {os.cpu_count()} cores; "
          f"{dt.datetime.now(dt.UTC):%Y-%m-%d %H:%M} UTC")
    with tempfile.TemporaryDirectory(prefix="leonid-cost-") as tmp:
        work = Path(tmp)
        ids = subset(args.histories, args.n_objects, work / "hist")
        print(f"{len(ids)} objects from {args.histories} (first by NORAD id), {args.cases + 1} cases, historical")
        if args.profile:
            profile(work / "hist", args.cases, work, args.top)
            return 0
        base = None
        if args.baseline:
            base = work / "baseline-tree"
            subprocess.run(["git", "-C", str(REPO), "worktree", "add", "--detach", str(base), args.baseline],
                           check=True, capture_output=True)
        try:
            # untimed: a fresh checkout compiles (and caches) the numba kernels on its first run
            one = work / "hist-warm"
            subset(args.histories, 2, one)
            for root, label in ((REPO, "warm-new"), (base, "warm-baseline")):
                if root is not None:
                    try:
                        measure(root, one, 1, work, label)
                    except SystemExit:  # e.g. both objects excluded: the kernels are loaded anyway
                        pass
            news, olds = [], []
            for r in range(args.repeats):  # interleaved, so both sides see the same load
                news.append(measure(REPO, work / "hist", args.cases, work, f"new{r}"))
                if base is not None:
                    olds.append(measure(base, work / "hist", args.cases, work, f"baseline{r}"))
        finally:
            if base is not None:
                subprocess.run(["git", "-C", str(REPO), "worktree", "remove", "--force", str(base)],
                               check=False, capture_output=True)
        new = median_run(news)
        print(f"this tree, {len(news)} cold run(s): CPU s per object "
              + ", ".join(f"{m['cpu_s_per_object']:.2f}" for m in news))
        if olds:
            old = median_run(olds)
            print(f"baseline {args.baseline}, {len(olds)} cold run(s): CPU s per object "
                  + ", ".join(f"{m['cpu_s_per_object']:.2f}" for m in olds))
            compare(new, old)
        else:
            print(f"cold run (median of {len(news)}): {new['cpu_s']:.1f} CPU s, {new['wall_s']:.1f} s wall, "
                  f"{new['n_objects']} objects scored -> {new['cpu_s_per_object']:.2f} CPU s per object "
                  f"(median CRPS {new['median_crps_days']:.2f} d)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
