"""``leonid design``: lifetime distribution of a design orbit against launch date, propellant sizing."""

from __future__ import annotations


def register(sub) -> None:
    from flows.commands.propagate import add_propulsion_arguments

    p = sub.add_parser("design", help="lifetime band of a design orbit against launch date (solar-cycle phasing)",
                       description="For launch dates from --launch-from to --launch-to every --step-months: "
                       "--cases dispersed cases with the forecast space weather (newest MSFC issue joined to the "
                       "observations, mean solar cycle beyond) -> lifetime percentiles and P(within 5 / 25 y).")
    add_orbit_arguments(p)
    from flows.commands import _args as A

    p.add_argument("--cb-source", choices=("tle", "discos"), default=None,
                   help="take the C_B of an existing reference object --norad-ids instead of --cb / --area-m2: "
                        "tle = filtered from its element sets in --histories, discos = 2.2 xSectAvg / mass "
                        "from the DISCOS table --discos")
    A.add_norad_ids(p, "the reference object of --cb-source, one NORAD id")
    p.add_argument("--histories", type=A.histories_dir, default=None, metavar="DIR", help="histories directory with the reference "
                   "object (--cb-source tle)")
    p.add_argument("--discos", type=A.existing_file, default=None, metavar="FILE", help="DISCOS object table (--cb-source discos; "
                   "Parquet/CSV: satno, mass [kg], xSectAvg [m^2])")
    p.add_argument("--launch-from", required=True, type=A.utc_date, metavar="DATE", help="first launch date (UTC)")
    p.add_argument("--launch-to", required=True, type=A.utc_date, metavar="DATE", help="last launch date (UTC)")
    p.add_argument("--step-months", type=A.positive_int, default=6, help="months between launch dates (default 6)")
    p.add_argument("--cases", type=A.positive_int, default=50, help="dispersed cases per launch date (default 50)")
    p.add_argument("--dispersion", type=A.float_in(0.0, 9.999), default=0.10, help="drag dispersion d (default 0.10)")
    p.add_argument("--max-years", type=A.positive_float, default=30.0, help="propagation horizon [years] (default 30)")
    p.add_argument("--size-propellant-years", type=A.positive_float, default=None, metavar="N",
                   help="also size the propellant that holds --hold-sma-alt-km for N years (needs --thrust-n, "
                   "--isp-s, --mass-kg, --hold-sma-alt-km)")
    p.add_argument("--confidence", type=A.float_in(0.0, 1.0), default=0.9, help="share of cases the sizing covers (default 0.9)")
    add_propulsion_arguments(p)
    A.add_out_dir(p, what="design.json, design.md and the figure")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.add_argument("--quiet", action="store_true", help="no progress output")
    p.set_defaults(func=run)


def add_orbit_arguments(p, required: bool = True) -> None:
    """Mean perigee/apogee/inclination and the C_B (given, or Cd A / m)."""
    from flows.commands import _args as A

    p.add_argument("--perigee-km", type=A.float_in(0.0, 100000.0), required=required, help="mean perigee altitude [km]")
    p.add_argument("--apogee-km", type=A.float_in(0.0, 100000.0), required=required, help="mean apogee altitude [km]")
    p.add_argument("--inc-deg", type=A.float_in(0.0, 180.0, unit=" deg"), required=required, help="inclination [deg]")
    p.add_argument("--cb", type=A.float_in(1e-6, 100.0, unit=" m^2/kg"), default=None, help="ballistic coefficient Cd A / m [m^2/kg] (at the wet mass)")
    p.add_argument("--area-m2", type=A.positive_float, default=None, help="mean cross-section [m^2] (with --mass-kg)")
    p.add_argument("--cd", type=A.positive_float, default=2.2, help="drag coefficient with --area-m2 (default 2.2)")


def cb_from_args(args) -> tuple[float, str]:
    """(C_B [m^2/kg], how it was obtained) from --cb or --mass-kg/--area-m2/--cd."""
    from leonid_core.operations.design import cb_from_mass_area

    if args.cb is not None:
        if args.area_m2 is not None:
            raise ValueError("give either --cb or --mass-kg with --area-m2, not both")
        return float(args.cb), "given"
    if args.area_m2 is None or args.mass_kg is None:
        raise ValueError("C_B: give --cb, or --mass-kg and --area-m2 (with --cd, default 2.2)")
    return cb_from_mass_area(args.mass_kg, args.area_m2, args.cd), (
        f"Cd {args.cd:g} x {args.area_m2:g} m^2 / {args.mass_kg:g} kg")


def reference_cb(args) -> tuple[float, str]:
    """(C_B [m^2/kg], how) of the reference object ``--norad-ids`` for ``--cb-source``: ``discos``
    its DISCOS 2.2 xSectAvg / mass; ``tle`` filtered from all its element sets in ``--histories``
    that the observed space weather covers (the forecast's estimator)."""
    if args.cb is not None or args.area_m2 is not None:
        raise ValueError("give --cb-source (a reference object's C_B) or --cb / --area-m2, not both")
    if args.norad_id is None:
        raise ValueError(f"--cb-source {args.cb_source} needs --norad-ids (the reference object)")
    nid = int(args.norad_id)
    if args.cb_source == "discos":
        from leonid_core.catalog.discos import load_discos_cb

        if not args.discos:
            raise ValueError("--cb-source discos needs --discos FILE (a DISCOS object table)")
        try:
            cb = load_discos_cb(args.discos, norad_ids=[nid]).cb_m2_per_kg(nid)
        except KeyError as exc:
            raise ValueError(str(exc.args[0])) from None
        return cb, f"DISCOS 2.2 x xSectAvg / mass of NORAD {nid} ({args.discos})"
    import numpy as np

    from leonid_core.io.spaceweather_files import latest_history
    from leonid_core.io.tle_store import load_histories_dir
    from leonid_core.operations.lifetime_forecast import cb_from_element_sets, last_observed_mjd
    from leonid_core.timeutil import mjd_to_iso

    if not args.histories:
        raise ValueError("--cb-source tle needs --histories DIR (with the reference object --norad-ids)")
    hs = load_histories_dir(args.histories, norad_ids=[nid])
    if nid not in hs.histories:
        raise ValueError(f"reference object {nid}: no element sets in {args.histories} "
                         f"({'; '.join(str(p) for p in hs.report.object_problems) or 'not in its index.csv'})")
    history = latest_history()
    table = hs.histories[nid].sort_values("epoch_mjd")
    est, cb_end, skipped = cb_from_element_sets(nid, table, history, last_observed_mjd(history, np.inf))
    return float(est.cb_m2_per_kg), (f"TLE estimate of NORAD {nid}: {est.cb_m2_per_kg:.5f} ± "
                                     f"{est.cb_sigma_m2_per_kg:.5f} m^2/kg filtered from its element sets to "
                                     f"{mjd_to_iso(cb_end)[:10]} ({skipped} later set(s) beyond the observed "
                                     "space weather skipped)")


def launch_dates(start: str, end: str, step_months: int) -> list:
    import pandas as pd

    if step_months < 1:
        raise ValueError("--step-months must be >= 1")
    t0, t1 = pd.Timestamp(start), pd.Timestamp(end)
    if t1 < t0:
        raise ValueError(f"--launch-to {end} is before --launch-from {start}")
    out, k = [], 0
    while (t := t0 + pd.DateOffset(months=k * step_months)) <= t1:
        out.append(t)
        k += 1
    return out


def run(args) -> int:
    import json
    from pathlib import Path

    import numpy as np

    from flows.commands.propagate import propulsion_from_args
    from leonid_core.dynamics.propagator import MeanElements
    from leonid_core.operations import design
    from leonid_core.timeutil import mjd_to_iso, to_mjd
    from tasks.progress import announce, progress_enabled, stage_progress

    from leonid_core.errors import UsageError

    progress_enabled(not args.quiet and not args.json)
    if args.norad_ids and len(args.norad_ids) > 1:
        raise UsageError(f"--norad-ids: give one reference object, got {len(args.norad_ids)}")
    args.norad_id = args.norad_ids[0] if args.norad_ids else None
    if args.cb_source is None and (args.norad_id is not None or args.discos or args.histories):
        raise ValueError("--norad-ids / --discos / --histories name the reference object of --cb-source tle|discos")
    cb, cb_source = reference_cb(args) if args.cb_source else cb_from_args(args)
    el = MeanElements.from_perigee_apogee(args.perigee_km, args.apogee_km, args.inc_deg)
    propulsion = propulsion_from_args(args)
    dates = launch_dates(args.launch_from, args.launch_to, args.step_months)
    if args.size_propellant_years is not None and propulsion is None and None in (
            args.thrust_n, args.isp_s, args.mass_kg, args.hold_sma_alt_km):
        raise ValueError("--size-propellant-years needs --thrust-n, --isp-s, --mass-kg and --hold-sma-alt-km")
    if args.out:
        announce(f"outputs in {args.out}")
    rows, samples = [], []
    with stage_progress("design", len(dates), unit="launch dates") as bar:
        for t in dates:
            start = float(to_mjd(t.to_pydatetime()))
            s = design.dispersed_lifetimes(el, start, cb, n_cases=args.cases, dispersion=args.dispersion,
                                           propulsion=propulsion, max_years=args.max_years)
            row = {"launch": mjd_to_iso(start)[:10], **design.lifetime_stats(s.lifetime_years)}
            if propulsion is not None:
                p = s.result.propulsion
                row["delta_v_m_s_p50"] = float(np.median(p["delta_v_m_s"]))
                row["propellant_used_kg_p50"] = float(np.median(p["propellant_used_kg"]))
            if args.size_propellant_years is not None:
                row["propellant_sizing"] = design.size_propellant(
                    el, start, cb, hold_years=args.size_propellant_years, confidence=args.confidence,
                    thrust_n=args.thrust_n, isp_s=args.isp_s, mass_kg=args.mass_kg,
                    hold_sma_alt_km=args.hold_sma_alt_km, cb_tracks_mass=not args.cb_fixed, n_cases=args.cases,
                    dispersion=args.dispersion)
            rows.append(row)
            samples.append(s)
            bar.advance()
    out = {"orbit": {"perigee_km": args.perigee_km, "apogee_km": args.apogee_km, "inc_deg": args.inc_deg},
           "cb_m2_per_kg": cb, "cb_source": cb_source, "cases": args.cases, "dispersion": args.dispersion,
           "max_years": args.max_years, "space_weather": samples[0].space_weather if samples else None, "rows": rows}
    if args.out:
        out["report"] = _write(Path(args.out), out, dates, samples)
    if args.json:
        print(json.dumps(out, indent=2))
        return 0
    print(f"design {args.perigee_km:g} x {args.apogee_km:g} km at {args.inc_deg:g} deg, C_B {cb:.4f} m^2/kg "
          f"({cb_source}); {args.cases} cases per launch date")
    print(f"{'launch':>10} {'p05 y':>7} {'p50 y':>7} {'p95 y':>7} {'P(<5y)':>7} {'P(<25y)':>8}"
          + (f" {'propellant kg':>14}" if args.size_propellant_years is not None else ""))
    fmt = lambda v: f"{v:7.2f}" if v is not None else f"{'>' + str(int(args.max_years)):>7}"  # noqa: E731
    for r in rows:
        q = r["lifetime_years"]
        extra = (f" {r['propellant_sizing']['propellant_kg']:>14.2f}" if "propellant_sizing" in r else "")
        print(f"{r['launch']:>10} {fmt(q['p05'])} {fmt(q['p50'])} {fmt(q['p95'])} {r['p_within_5y']:>7.2f} "
              f"{r['p_within_25y']:>8.2f}{extra}")
    if args.size_propellant_years is not None:
        print(f"propellant: the {100 * args.confidence:.0f} % quantile over the cases of the propellant burnt holding "
              f"{args.hold_sma_alt_km:g} km for {args.size_propellant_years:g} years")
    if args.out:
        print(f"report: {out['report']['markdown']}")
    return 0


def _write(out_dir, out: dict, dates, samples) -> dict:
    import json

    import numpy as np

    from leonid_core.io.atomic import atomic_write_text
    from leonid_core.operations.design import default_forecast
    from leonid_core.operations.report_markdown import design_markdown
    from leonid_core.plotting.lifetime import plot_lifetime_band
    from leonid_core.timeutil import to_mjd

    out_dir.mkdir(parents=True, exist_ok=True)
    launch = np.array([float(to_mjd(t.to_pydatetime())) for t in dates])
    horizon = np.nanmax([np.nanmax(np.where(np.isfinite(s.lifetime_years), s.lifetime_years, 0)) for s in samples])
    grid = np.arange(launch[0], launch[-1] + max(horizon, 1.0) * 365.25, 10.0)
    f107 = default_forecast(launch[0], [0.0])[0].f107_curve(grid)
    nan = float("nan")
    q = {k: np.array([r["lifetime_years"][k] if r["lifetime_years"][k] is not None else nan for r in out["rows"]])
         for k in ("p05", "p50", "p95")}
    plot_lifetime_band(launch, q["p05"], q["p50"], q["p95"], out_dir / "design_lifetime_band.png", grid, f107,
                       title=f"{out['orbit']['perigee_km']:g} x {out['orbit']['apogee_km']:g} km, "
                             f"{out['orbit']['inc_deg']:g} deg, C_B {out['cb_m2_per_kg']:.4f} m^2/kg")
    report = {"json": str(out_dir / "design.json"), "markdown": str(out_dir / "design.md"),
              "figure": "design_lifetime_band.png"}
    atomic_write_text(out_dir / "design.json", json.dumps(out | {"report": report}, indent=2) + "\n")
    atomic_write_text(out_dir / "design.md", design_markdown(out, report["figure"]))
    return report
