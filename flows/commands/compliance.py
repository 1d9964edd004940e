"""``leonid compliance``: FCC 5-year and 25-year (IADC / ISO 24113) disposal verdicts from the
Monte Carlo lifetime distribution after an end-of-mission date, for an object or a design."""

from __future__ import annotations


def register(sub) -> None:
    from flows.commands.design import add_orbit_arguments

    p = sub.add_parser("compliance", help="post-mission disposal compliance (FCC 5-year rule, 25-year guideline)",
                       description="The orbit at end of mission (a design's, or an object's latest element set "
                       "from --histories) -> dispersed lifetimes with the forecast space weather -> P(re-entry "
                       "within 5 / 25 years) and a verdict at --confidence.")
    from flows.commands import _args as A

    p.add_argument("--end-of-mission", required=True, type=A.utc_date, metavar="DATE",
                   help="end-of-mission date (UTC ISO 8601)")
    p.add_argument("--histories", type=A.histories_dir, default=None, metavar="DIR",
                   help="object: histories directory (with --norad-ids); "
                   "the orbit is its latest element set up to the end of mission, C_B from its element sets")
    A.add_norad_ids(p, "the object, one NORAD id (--histories and/or --discos)")
    p.add_argument("--discos", type=A.existing_file, default=None, metavar="FILE",
                   help="C_B = 2.2 x mean cross-section / mass of --norad-ids from this DISCOS object table "
                        "(instead of the element sets)")
    add_orbit_arguments(p, required=False)
    p.add_argument("--mass-kg", type=A.positive_float, default=None, help="mass at end of mission [kg] (with --area-m2)")
    p.add_argument("--cases", type=A.positive_int, default=100, help="dispersed cases (default 100)")
    p.add_argument("--dispersion", type=A.float_in(0.0, 9.999), default=0.10, help="drag dispersion d (default 0.10)")
    p.add_argument("--confidence", type=A.float_in(0.0, 1.0), default=0.9, help="probability a rule must be met with (default 0.9)")
    p.add_argument("--max-years", type=A.positive_float, default=30.0, help="propagation horizon [years] (default 30)")
    A.add_out_dir(p, what="compliance.json, compliance.md and the figure")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.add_argument("--quiet", action="store_true", help="no progress output")
    p.set_defaults(func=run)


def _object_orbit(args, eom_mjd: float, assumptions: list[str]):
    """(MeanElements, epoch, C_B or None, subject) of --norad-ids from --histories."""
    from leonid_core.backtest.setup import mean_elements_from_row
    from leonid_core.elements.history import parse_history_file
    from leonid_core.io.tle_store import resolve_histories_dir
    from leonid_core.timeutil import mjd_to_iso

    entries, _, report = resolve_histories_dir(args.histories, norad_ids=[args.norad_id])
    if not entries:
        raise ValueError(f"object {args.norad_id} not in {args.histories}: "
                         + "; ".join(str(p) for p in report.object_problems))
    table, _ = parse_history_file(entries[0].path, entries[0].fmt, expected_norad_id=args.norad_id)
    t = table[table["epoch_mjd"] <= eom_mjd].sort_values("epoch_mjd")
    if t.empty:
        raise ValueError(f"object {args.norad_id}: no element set at or before the end of mission")
    row = t.iloc[-1]
    assumptions.append(f"orbit: the mean elements of the latest element set at or before the end of mission "
                       f"({mjd_to_iso(float(row['epoch_mjd']))[:16]}, {entries[0].path}); the object is assumed "
                       "to keep that orbit until the end of mission")
    return mean_elements_from_row(row), t, f"NORAD {args.norad_id}"


def run(args) -> int:
    import json
    from pathlib import Path

    from leonid_core.errors import UsageError

    if args.norad_ids and len(args.norad_ids) > 1:
        raise UsageError(f"--norad-ids: give one object, got {len(args.norad_ids)}")
    args.norad_id = args.norad_ids[0] if args.norad_ids else None

    from flows.commands.design import cb_from_args
    from leonid_core.dynamics.propagator import MeanElements
    from leonid_core.operations import design
    from leonid_core.timeutil import mjd_to_iso, to_mjd
    from tasks.progress import announce, progress_enabled, stage_progress

    progress_enabled(not args.quiet and not args.json)
    eom = float(to_mjd(args.end_of_mission))
    assumptions: list[str] = []
    table = None
    if args.histories:
        if args.norad_id is None:
            raise ValueError("--histories needs --norad-ids")
        el, table, subject = _object_orbit(args, eom, assumptions)
    else:
        if None in (args.perigee_km, args.apogee_km, args.inc_deg):
            raise ValueError("give the orbit (--perigee-km, --apogee-km, --inc-deg) or --histories with --norad-ids")
        el = MeanElements.from_perigee_apogee(args.perigee_km, args.apogee_km, args.inc_deg)
        subject = (f"NORAD {args.norad_id}" if args.norad_id else "design") + (
            f" {args.perigee_km:g} x {args.apogee_km:g} km, {args.inc_deg:g} deg")
        assumptions.append("orbit: the given mean perigee/apogee altitudes (above 6378.137 km) and inclination "
                           "at the end of mission")
    if args.discos:
        from leonid_core.catalog.discos import load_discos_cb

        if args.norad_id is None:
            raise ValueError("--discos needs --norad-ids")
        try:
            cb = load_discos_cb(args.discos, norad_ids=[args.norad_id]).cb_m2_per_kg(args.norad_id)
        except KeyError as exc:
            raise ValueError(str(exc.args[0])) from None
        assumptions.append(f"C_B {cb:.5f} m^2/kg from DISCOS mass and mean cross-section with Cd 2.2 ({args.discos})")
    elif args.cb is None and args.area_m2 is None and table is not None:
        from leonid_core.operations.lifetime_forecast import cb_from_element_sets, last_observed_mjd
        from leonid_core.io.spaceweather_files import latest_history

        history = latest_history()
        est, cb_end, skipped = cb_from_element_sets(args.norad_id, table, history, last_observed_mjd(history, eom))
        cb = float(est.cb_m2_per_kg)
        assumptions.append(f"C_B {cb:.5f} ± {est.cb_sigma_m2_per_kg:.5f} m^2/kg filtered from all its element sets "
                           f"to {mjd_to_iso(cb_end)[:10]} (observed space weather; {skipped} later set(s) skipped)")
    else:
        cb, how = cb_from_args(args)
        assumptions.append(f"C_B {cb:.5f} m^2/kg ({how})")
    if args.out:
        announce(f"outputs in {args.out}")
    with stage_progress("compliance", 1, unit="Monte Carlo") as bar:
        s = design.dispersed_lifetimes(el, eom, cb, n_cases=args.cases, dispersion=args.dispersion,
                                       seed_id=args.norad_id or 0, max_years=args.max_years)
        bar.advance()
    c = design.compliance(s, args.confidence)
    assumptions += [f"space weather: {s.space_weather}",
                    f"Monte Carlo: nominal + {args.cases} cases, drag scale log-uniform within 1/(1+d)..(1+d), "
                    f"d = {args.dispersion:g}, and the solar flux at k sigma of the MSFC issue, k ~ N(0, 1)",
                    "re-entry: the mean SMA altitude below 300 km (the remaining life below it is days to weeks)",
                    f"cases still in orbit after {args.max_years:g} years count as not meeting either rule"]
    rep = {"subject": subject, "end_of_mission": mjd_to_iso(eom)[:10], "cb_m2_per_kg": cb, "n_cases": s.n_cases,
           "max_years": args.max_years, "compliance": c, "assumptions": assumptions}
    if args.out:
        rep["report"] = _write(Path(args.out), rep, s)
    if args.json:
        print(json.dumps(rep, indent=2))
        return 0
    print(f"compliance of {subject} from end of mission {rep['end_of_mission']} ({s.n_cases} cases):")
    for r in c["rules"]:
        print(f"  {r['rule']}: P(re-entry within {r['limit_years']:g} y) = {100 * r['probability']:.0f} % -> "
              f"{r['verdict'].upper()} (at {100 * c['confidence']:.0f} % confidence)")
    for a in assumptions:
        print(f"  assumption: {a}")
    if args.out:
        print(f"report: {rep['report']['markdown']}")
    return 0


def _write(out_dir, rep: dict, sample) -> dict:
    import json

    from leonid_core.io.atomic import atomic_write_text
    from leonid_core.operations.report_markdown import compliance_markdown
    from leonid_core.plotting.lifetime import plot_compliance

    out_dir.mkdir(parents=True, exist_ok=True)
    plot_compliance(sample.lifetime_years, out_dir / "compliance_lifetime.png",
                    title=f"{rep['subject']}: lifetime after end of mission {rep['end_of_mission']}")
    report = {"json": str(out_dir / "compliance.json"), "markdown": str(out_dir / "compliance.md"),
              "figure": "compliance_lifetime.png"}
    atomic_write_text(out_dir / "compliance.json", json.dumps(rep | {"report": report}, indent=2) + "\n")
    atomic_write_text(out_dir / "compliance.md", compliance_markdown(rep, report["figure"]))
    return report
