"""Catalog-scale benchmark (issue 14.4): N LEO objects x 100 cases through the forecast flow on a
local Dask cluster (a scheduler and 2 workers as separate processes).

    python bench/catalog_scale.py [--n-objects 40] [--cases 100] [--at 2025-03-01]
        [--satcat satcat.csv --discos discos_objects.parquet] [--workers 2] [--json]
    python bench/catalog_scale.py --write-extract --satcat satcat.csv --discos discos_objects.parquet

Population: the LEO objects of the SATCAT (not decayed, perigee > 0, apogee < 2000 km) that have a
usable DISCOS C_B (Cd 2.2 x xSectAvg / mass, :func:`leonid_core.catalog.discos.load_discos_cb`).
Without ``--satcat/--discos`` the repo's own extract ``bench/data/leo_catalog_extract.csv`` is used
(every such object: norad_id, object_type, perigee/apogee [km], inclination [deg], mass [kg],
xSectAvg [m^2]; written from the two files by ``--write-extract``).

N objects are drawn uniformly (``--seed``) from that population. Each gets a synthetic element-set
history: 4 TLEs one day apart ending half a day before ``--at`` (SGP4 mean motion from the SATCAT
perigee/apogee, its inclination, random RAAN / argument of perigee / mean anomaly, the RAAN and
perigee advanced by the J2 rates, BSTAR from the DISCOS C_B), written as a histories directory; the
forecast runs with ``cb_source=discos`` (that C_B), ``cases`` dispersed cases (plus the nominal),
the default solar forecast and C_B method, on a FRESH artefact store (everything computed), via
Prefect (a temporary local server) on the cluster.

Measured: wall time of the flow; CPU seconds of the worker processes (user + system, from
/proc, before/after); peak RSS per worker (VmHWM of each worker process, i.e. the kernel's
high-water mark, read at the end); the forecast step's own compute seconds per object (artefact
meta). Reported: objects per hour per core (= objects / worker CPU hours, and = objects / (wall
hours x workers)), peak RSS per worker against the 2 GiB budget, and the wall time of the
~25,000-object LEO catalogue on a 64-core cluster extrapolated from the CPU-based rate
(25,000 / (rate x 64), assuming the same per-object cost, i.e. the same altitude distribution).
"""

from __future__ import annotations

import argparse
import datetime as dt
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
EXTRACT = REPO / "bench" / "data" / "leo_catalog_extract.csv"
EXTRACT_COLUMNS = ["norad_id", "object_type", "perigee_km", "apogee_km", "inclination_deg", "mass_kg",
                   "xsect_avg_m2"]
#: the LEO catalogue the extrapolation is for (SATCAT LEO objects, not decayed, apogee < 2000 km:
#: 23,951 in the March 2025 snapshot; ~25,000 in the issue)
CATALOG_SIZE = 25_000
CLUSTER_CORES = 64
R_TLE_KM = 6378.135  # WGS-72, the radius SATCAT perigee/apogee heights refer to
GIB = 1024.0**3


# --------------------------------------------------------------------------- population
def leo_population(satcat: Path, discos: Path) -> pd.DataFrame:
    """SATCAT LEO objects (not decayed, perigee > 0, apogee < 2000 km) with a usable DISCOS C_B."""
    from leonid_core.catalog.discos import load_discos_cb

    s = pd.read_csv(satcat, usecols=["NORAD_CAT_ID", "OBJECT_TYPE", "INCLINATION", "APOGEE", "PERIGEE",
                                     "HAS_DECAYED"])
    for col in ("NORAD_CAT_ID", "INCLINATION", "APOGEE", "PERIGEE", "HAS_DECAYED"):
        s[col] = pd.to_numeric(s[col], errors="coerce")
    leo = s[(s["HAS_DECAYED"] == 0) & (s["PERIGEE"] > 0) & (s["APOGEE"] < 2000) & (s["APOGEE"] >= s["PERIGEE"])]
    cat = load_discos_cb(discos, norad_ids=leo["NORAD_CAT_ID"].astype(int).tolist())
    t = cat.table.rename(columns={"xsect_avg_m2": "xsect_avg_m2", "mass_kg": "mass_kg"})
    m = leo.merge(t[["norad_id", "mass_kg", "xsect_avg_m2"]], left_on="NORAD_CAT_ID", right_on="norad_id")
    out = pd.DataFrame({"norad_id": m["norad_id"].astype(int), "object_type": m["OBJECT_TYPE"],
                        "perigee_km": m["PERIGEE"], "apogee_km": m["APOGEE"], "inclination_deg": m["INCLINATION"],
                        "mass_kg": m["mass_kg"], "xsect_avg_m2": m["xsect_avg_m2"]})
    out.attrs["n_leo"] = int(len(leo))
    return out.sort_values("norad_id", ignore_index=True)


def read_extract(path: Path) -> pd.DataFrame:
    df = pd.read_csv(path, comment="#")
    missing = [c for c in EXTRACT_COLUMNS if c not in df.columns]
    if missing:
        raise SystemExit(f"{path}: catalogue extract lacks columns {missing}")
    return df


# --------------------------------------------------------------------------- synthetic histories
def synthetic_tles(row, at_mjd: float, rng: np.random.Generator, n_sets: int = 4) -> list[str]:
    """``n_sets`` 3-line element sets of one object, one day apart, the last half a day before at."""
    from sgp4.api import WGS72, Satrec
    from sgp4.exporter import export_tle

    from leonid_core.catalog.discos import DISCOS_CD

    mu = 398600.8  # km^3/s^2, WGS-72
    a = R_TLE_KM + 0.5 * (row.perigee_km + row.apogee_km)
    e = (row.apogee_km - row.perigee_km) / (2.0 * a)
    n_rad_s = np.sqrt(mu / a**3)
    inc = np.deg2rad(row.inclination_deg)
    p = a * (1 - e * e)
    j2 = 1.082616e-3
    k = 1.5 * j2 * (R_TLE_KM / p) ** 2 * n_rad_s * 86400.0  # rad/day
    raan_rate, argp_rate = -k * np.cos(inc), 0.5 * k * (5 * np.cos(inc) ** 2 - 1)
    cb = DISCOS_CD * row.xsect_avg_m2 / row.mass_kg
    bstar = cb * 0.156892 / 2.0  # C_B = 2 B* / (R rho0), leonid_core.drag.estimation
    raan0, argp0, m0 = rng.uniform(0, 2 * np.pi, 3)
    lines = []
    for j in range(n_sets):
        t = at_mjd - 0.5 - (n_sets - 1 - j)
        dtd = t - (at_mjd - 0.5)
        s = Satrec()
        s.sgp4init(WGS72, "i", int(row.norad_id), t - 33281.0, min(bstar, 0.9), 0.0, 0.0, e,
                   (argp0 + argp_rate * dtd) % (2 * np.pi), inc, (m0 + n_rad_s * 86400.0 * dtd) % (2 * np.pi),
                   n_rad_s * 60.0, (raan0 + raan_rate * dtd) % (2 * np.pi))
        l1, l2 = export_tle(s)
        lines += [f"OBJ {int(row.norad_id)}", l1, l2]
    return lines


def write_histories(sample: pd.DataFrame, at_mjd: float, dst: Path, seed: int) -> tuple[Path, Path]:
    """histories/ + index.csv of the synthetic element sets, and the DISCOS table of the sample."""
    rng = np.random.default_rng(seed)
    (dst / "histories").mkdir(parents=True)
    for row in sample.itertuples():
        (dst / "histories" / f"{int(row.norad_id)}.tle").write_text("\n".join(synthetic_tles(row, at_mjd, rng)) + "\n")
    pd.DataFrame({"norad_id": sample["norad_id"].astype(int), "object_name": [f"OBJ {n}" for n in sample["norad_id"]],
                  "object_type": sample["object_type"], "decay_date": "", "format": "3le",
                  "source": "synthetic (SATCAT orbit, DISCOS C_B)"}).to_csv(dst / "index.csv", index=False)
    discos = dst / "discos_sample.csv"
    pd.DataFrame({"satno": sample["norad_id"].astype(int), "mass": sample["mass_kg"],
                  "xSectAvg": sample["xsect_avg_m2"], "name": [f"OBJ {n}" for n in sample["norad_id"]]}
                 ).to_csv(discos, index=False)
    return dst, discos


# --------------------------------------------------------------------------- cluster
def _proc_cpu_s(pid: int) -> float:
    """User + system CPU seconds of a process and its waited-for children (/proc/PID/stat)."""
    f = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    tick = os.sysconf("SC_CLK_TCK")
    return sum(int(x) for x in f[11:15]) / tick  # utime stime cutime cstime


def _proc_hwm_bytes(pid: int) -> float:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmHWM:"):
            return float(line.split()[1]) * 1024.0
    return float("nan")


def start_cluster(work: Path, n_workers: int, env: dict) -> tuple[str, list[subprocess.Popen]]:
    from flows import runtime

    dask_cli = str(Path(sys.executable).with_name("dask"))
    sched = work / "scheduler"
    sched.mkdir()
    procs = [subprocess.Popen([dask_cli, "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
                               "--scheduler-file", str(sched / "scheduler.json")], cwd=sched, env=env,
                              stdout=subprocess.DEVNULL, stderr=open(sched / "log", "wb"))]  # noqa: SIM115
    runtime.wait_for_file(sched / "scheduler.json", procs[0], "dask scheduler")
    address = json.loads((sched / "scheduler.json").read_text())["address"]
    for i in range(n_workers):
        w = work / f"worker{i}"
        w.mkdir()
        # --no-nanny: the worker IS the process started here, so its CPU and VmHWM are read directly
        procs.append(subprocess.Popen([dask_cli, "worker", address, "--nthreads", "1", "--no-nanny",
                                       "--no-dashboard", "--host", "127.0.0.1", "--local-directory", str(w / "dask"),
                                       "--name", f"w{i}", "--memory-limit", "0"], cwd=w, env=env,
                                      stdout=subprocess.DEVNULL, stderr=open(w / "log", "wb")))  # noqa: SIM115
    return address, procs


def run(args) -> dict:
    import distributed

    from flows import runtime
    from flows.forecast import forecast, forecast_flow
    from leonid_core.timeutil import to_mjd

    if args.satcat or args.discos:
        if not (args.satcat and args.discos):
            raise SystemExit("--satcat and --discos go together")
        pop = leo_population(Path(args.satcat), Path(args.discos))
        n_leo = pop.attrs["n_leo"]
        source = f"{args.satcat} + {args.discos}"
    else:
        pop = read_extract(Path(args.extract))
        n_leo = int(open(args.extract).readline().split("n_leo=")[1].split()[0]) if "n_leo=" in open(
            args.extract).readline() else None
        source = str(args.extract)
    if args.n_objects > len(pop):
        raise SystemExit(f"--n-objects {args.n_objects} > {len(pop)} objects in the population")
    sample = pop.sample(n=args.n_objects, random_state=args.seed).sort_values("norad_id", ignore_index=True)
    at_mjd = float(to_mjd(args.at))
    print(f"population: {len(pop)} LEO objects with a DISCOS C_B ({source}; {n_leo} LEO objects in the SATCAT); "
          f"drawn {len(sample)} (seed {args.seed}): perigee median {sample['perigee_km'].median():.0f} km "
          f"(pop {pop['perigee_km'].median():.0f}), types {sample['object_type'].value_counts().to_dict()}")
    with tempfile.TemporaryDirectory(prefix="leonid-catalog-") as tmp:
        work = Path(tmp)
        hist, discos = write_histories(sample, at_mjd, work / "hist", args.seed)
        env = {k: v for k, v in os.environ.items() if k != "LEONID_ARTEFACTS"}
        env["PYTHONPATH"] = os.pathsep.join([str(REPO), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
        address, procs = start_cluster(work, args.workers, env)
        try:
            with distributed.Client(address, timeout=60) as client:
                client.wait_for_workers(args.workers, timeout=120)
                worker_pids = sorted(client.run(os.getpid).values())
            cpu0 = {pid: _proc_cpu_s(pid) for pid in worker_pids}
            params = {"histories": str(hist), "at": args.at, "cases": args.cases, "cb_source": "discos",
                      "discos": str(discos), "artefacts": str(work / "artefacts")}
            t0 = time.perf_counter()
            summary = runtime.run_flow(forecast_flow, params, impl=forecast, runner="dask", dask_address=address)
            wall = time.perf_counter() - t0
            cpu = {pid: _proc_cpu_s(pid) - cpu0[pid] for pid in worker_pids}
            hwm = {pid: _proc_hwm_bytes(pid) for pid in worker_pids}
        finally:
            runtime.stop_processes(procs)
        compute = []
        for meta in (work / "artefacts" / "forecast").glob("*/meta.json"):
            compute.append(float(json.loads(meta.read_text()).get("compute_seconds", np.nan)))
    n_ok = len(summary["forecasts"])
    excluded = summary.get("excluded", [])
    cpu_total = sum(cpu.values())
    rate_cpu = n_ok / (cpu_total / 3600.0)
    rate_wall = n_ok / (wall / 3600.0 * args.workers)
    lifetimes = [f.get("median_lifetime_years") for f in summary["forecasts"]]
    res = {
        "machine": f"{platform.node()} {platform.machine()}, {os.cpu_count()} cores",
        "date_utc": f"{dt.datetime.now(dt.UTC):%Y-%m-%d %H:%M}", "load_average_1min_end": os.getloadavg()[0],
        "n_objects": len(sample), "n_forecast": n_ok, "n_excluded": len(excluded),
        "excluded_reasons": sorted({e["reason"] for e in excluded})[:5],
        "cases": args.cases + 1, "workers": args.workers, "at": args.at,
        "wall_s": wall, "worker_cpu_s": cpu_total, "worker_cpu_s_per_object": cpu_total / max(n_ok, 1),
        "step_compute_s_per_object_median": float(np.median(compute)) if compute else None,
        "objects_per_hour_per_core_cpu": rate_cpu, "objects_per_hour_per_core_wall": rate_wall,
        "peak_rss_per_worker_gib": [hwm[p] / GIB for p in worker_pids],
        "median_lifetime_years_median": (float(np.median([x for x in lifetimes if x is not None]))
                                         if any(x is not None for x in lifetimes) else None),
        "extrapolated_catalog_wall_h_64_cores": CATALOG_SIZE / (rate_cpu * CLUSTER_CORES),
    }
    return res


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n-objects", type=int, default=40)
    ap.add_argument("--cases", type=int, default=100, help="dispersed cases per object (plus the nominal one)")
    ap.add_argument("--at", default="2025-03-01", help="forecast date (the SATCAT snapshot is ~2025-03)")
    ap.add_argument("--satcat", default=None, help="SATCAT CSV (with --discos: draw from these files)")
    ap.add_argument("--discos", default=None, help="DISCOS object table (Parquet/CSV)")
    ap.add_argument("--extract", default=str(EXTRACT), help="the repo's catalogue extract (default)")
    ap.add_argument("--write-extract", action="store_true",
                    help="write the extract from --satcat/--discos and exit")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    if args.write_extract:
        if not (args.satcat and args.discos):
            raise SystemExit("--write-extract needs --satcat and --discos")
        pop = leo_population(Path(args.satcat), Path(args.discos))
        Path(args.extract).parent.mkdir(parents=True, exist_ok=True)
        with open(args.extract, "w") as fh:
            fh.write(f"# n_leo={pop.attrs['n_leo']} SATCAT LEO objects (not decayed, apogee < 2000 km); these "
                     f"{len(pop)} have a usable DISCOS mass/xSectAvg. From {Path(args.satcat).name} + "
                     f"{Path(args.discos).name} by bench/catalog_scale.py --write-extract\n")
            pop[EXTRACT_COLUMNS].to_csv(fh, index=False, float_format="%.6g")
        print(f"wrote {args.extract}: {len(pop)} objects ({pop.attrs['n_leo']} LEO in the SATCAT)")
        return 0
    os.environ.setdefault("PREFECT_HOME", tempfile.mkdtemp(prefix="leonid-catalog-prefect-"))
    res = run(args)
    if args.json:
        print(json.dumps(res, indent=2))
    else:
        print(f"machine: {res['machine']}; {res['date_utc']} UTC; load average at the end {res['load_average_1min_end']:.1f}")
        print(f"{res['n_forecast']} of {res['n_objects']} objects forecast x {res['cases']} cases "
              f"({res['n_excluded']} excluded: {res['excluded_reasons']}) on {res['workers']} Dask workers")
        print(f"wall {res['wall_s']:.0f} s; worker CPU {res['worker_cpu_s']:.0f} s = "
              f"{res['worker_cpu_s_per_object']:.1f} CPU s per object (forecast step compute, median "
              f"{res['step_compute_s_per_object_median']:.1f} s)")
        print(f"objects per hour per core: {res['objects_per_hour_per_core_cpu']:.0f} (CPU-based), "
              f"{res['objects_per_hour_per_core_wall']:.0f} (wall x workers, shared machine)")
        print("peak RSS per worker: " + ", ".join(f"{g:.2f} GiB" for g in res["peak_rss_per_worker_gib"])
              + " (budget 2 GiB)")
        print(f"extrapolated: {CATALOG_SIZE} LEO objects on {CLUSTER_CORES} cores -> "
              f"{res['extrapolated_catalog_wall_h_64_cores']:.1f} h wall")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
