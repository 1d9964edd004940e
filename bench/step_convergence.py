"""Step-size convergence of the Leonid propagator under constant space weather.

For five orbits (the seed case and four lifetime cases: circular 400 km, sun-synchronous
550 km, eccentric 250 x 1500 km, polar 350 km) propagate with several step controls
(``max_angle_rad`` / ``max_dh_km``) and compare with a converged run (0.1 rad / 0.25 km):
the lifetime [days] for cases that decay, the final mean SMA [km] otherwise. Prints the
error, the number of RK4 steps and the runtime (median of ``--repeats``) per setting.

    python bench/step_convergence.py [--repeats 3] [--json]

Only smooth sources are concerned: daily drivers cap the step at 1 day (2 days for the
forecast source) before either control binds, except max_dh_km in the last days.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from leonid_core.dynamics.propagator import MeanElements, propagate
from leonid_core.spaceweather.source import ConstantSpaceWeather

EPOCH_MJD = 58849.0  # 2020-01-01
CASES = [
    # name, (perigee km, apogee km, inc deg), C_B m^2/kg, F10.7, Ap, max days
    ("seed 480x620 km 51.5 deg, 365 d", (480.0, 620.0, 51.5), 0.033, 180.0, 4.0, 365.0),
    ("circular 400 km 51.6 deg", (398.0, 402.0, 51.6), 0.01, 150.0, 10.0, 20 * 365.0),
    ("SSO 550 km 97.6 deg", (545.0, 555.0, 97.6), 0.02, 120.0, 8.0, 40 * 365.0),
    ("eccentric 250x1500 km 28.5 deg", (250.0, 1500.0, 28.5), 0.01, 150.0, 10.0, 40 * 365.0),
    ("polar 350 km 85 deg", (345.0, 355.0, 85.0), 0.03, 200.0, 15.0, 5 * 365.0),
]
REFERENCE = (0.1, 0.25)
SETTINGS = [(0.6, 2.0), (1.0, 2.0), (1.0, 3.0), (1.5, 4.0), (2.0, 6.0)]


def run(case, setting, repeats):
    name, (hp, ha, inc), cb, f107, ap, days = case
    el = MeanElements.from_perigee_apogee(hp, ha, inc)
    sw = ConstantSpaceWeather(f107, ap)
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        res = propagate(el, EPOCH_MJD, cb, sw, max_days=days, max_angle_rad=setting[0], max_dh_km=setting[1])
        times.append(time.perf_counter() - t0)
    decayed = res.status[0] == "deorbited"
    value = float(res.lifetime_days[0]) if decayed else float(res.final_a_km[0])
    return {"value": value, "unit": "lifetime d" if decayed else "final a km", "n_steps": int(res.n_steps),
            "runtime_s": float(np.median(times))}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    run(CASES[0], SETTINGS[0], 1)  # compile / load the kernels outside the timings
    rows = []
    for case in CASES:
        ref = run(case, REFERENCE, 1)
        row = {"case": case[0], "reference": ref, "settings": []}
        for setting in SETTINGS:
            r = run(case, setting, args.repeats)
            r.update(max_angle_rad=setting[0], max_dh_km=setting[1], error=r["value"] - ref["value"],
                     rel_error=(r["value"] - ref["value"]) / ref["value"] if ref["unit"].startswith("life") else None)
            row["settings"].append(r)
        rows.append(row)
    if args.json:
        print(json.dumps(rows, indent=1))
        return 0
    head = " | ".join(f"{a:g} rad / {d:g} km" for a, d in SETTINGS)
    print(f"| case | converged ({REFERENCE[0]:g} rad / {REFERENCE[1]:g} km) | {head} |")
    print("|---|---|" + "---|" * len(SETTINGS))
    for row in rows:
        ref = row["reference"]
        cells = []
        for r in row["settings"]:
            err = f"{r['error']:+.3f}" + (f" ({100 * r['rel_error']:+.3f} %)" if r["rel_error"] is not None else "")
            cells.append(f"{err}, {r['n_steps']} steps, {1e3 * r['runtime_s']:.1f} ms")
        print(f"| {row['case']} | {ref['value']:.3f} {ref['unit']} ({ref['n_steps']} steps) | " + " | ".join(cells) + " |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
