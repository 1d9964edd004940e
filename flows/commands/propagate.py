"""``leonid propagate``: one semianalytic propagation from mean perigee/apogee elements."""

from __future__ import annotations

import json
import time

#: upper bound of a plausible ballistic coefficient Cd A/m [m^2/kg] (a 2.2 x 10 m^2 / 1 kg sail: 22)
MAX_CB_M2_PER_KG = 100.0


def register(sub) -> None:
    p = sub.add_parser(
        "propagate",
        help="propagate mean elements with J2 + drag until the 300 km crossing",
        description="Propagate MEAN elements (perigee/apogee altitudes above 6378.137 km) "
        "with the semianalytic J2 + NRLMSISE-00 drag propagator.",
    )
    from flows.commands import _args as A

    p.add_argument("--perigee-km", type=A.float_in(0.0, 100000.0), required=True,
                   help="mean perigee altitude [km] above R_E = 6378.137 km")
    p.add_argument("--apogee-km", type=A.float_in(0.0, 100000.0), required=True,
                   help="mean apogee altitude [km] (>= perigee)")
    p.add_argument("--inc-deg", type=A.float_in(0.0, 180.0, unit=" deg"), required=True,
                   help="inclination [deg], 0..180")
    p.add_argument("--raan-deg", type=A.float_in(-360.0, 360.0), default=0.0, help="RAAN [deg] (default 0)")
    p.add_argument("--argp-deg", type=A.float_in(-360.0, 360.0), default=0.0,
                   help="argument of perigee [deg] (default 0)")
    cb = p.add_mutually_exclusive_group(required=True)
    cb.add_argument("--cb", type=A.float_in(1e-6, MAX_CB_M2_PER_KG, unit=" m^2/kg"),
                    help=f"ballistic coefficient Cd*A/m [m^2/kg], 1e-6 .. {MAX_CB_M2_PER_KG:g}")
    cb.add_argument("--discos", type=A.existing_file, metavar="FILE",
                    help="take C_B = 2.2 xSectAvg/mass of --norad-ids (one object) from this DISCOS object "
                         "table (Parquet/CSV, the DRAMA/DAS-style input)")
    A.add_norad_ids(p, "the object for --discos (one NORAD id)")
    p.add_argument("--epoch", type=A.utc_date, required=True, metavar="DATE",
                   help="UTC epoch of the elements, ISO 8601 date/time")
    p.add_argument("--days", type=A.positive_float, default=50 * 365.25,
                   help="maximum duration [days > 0] (default 50 years)")
    p.add_argument("--threshold-km", type=A.positive_float, default=300.0,
                   help="deorbit mean SMA altitude [km] (default 300)")
    p.add_argument("--space-weather", choices=["constant", "historical"], default="constant",
                   help="constant (--f107/--ap) or the observed history (--space-weather-file or the newest file)")
    p.add_argument("--f107", type=A.float_in(1e-3, 1000.0, unit=" sfu"), default=150.0,
                   help="constant F10.7, daily and 81-day [sfu > 0] (default 150)")
    p.add_argument("--ap", type=A.float_in(0.0, 400.0), default=4.0, help="constant Ap, 0..400 (default 4)")
    A.add_space_weather_file(p)
    A.add_out_dir(p, what="element history (history.csv)")
    add_propulsion_arguments(p)
    p.add_argument("--json", action="store_true", help="print JSON")
    p.set_defaults(func=run)


def add_propulsion_arguments(p) -> None:
    """The propulsion flags (shared with ``leonid design``); all or none of them."""
    from flows.commands import _args as A

    g = p.add_argument_group("propulsive orbit control (hold a mean SMA altitude; leonid_core.dynamics.propulsion)")
    g.add_argument("--mass-kg", type=A.positive_float, default=None, help="wet mass at the epoch [kg]")
    g.add_argument("--thrust-n", type=A.positive_float, default=None, help="thrust [N]")
    g.add_argument("--isp-s", type=A.positive_float, default=None, help="specific impulse [s]")
    g.add_argument("--propellant-kg", type=A.nonnegative_float, default=None, help="propellant at the epoch [kg]")
    g.add_argument("--hold-sma-alt-km", type=A.positive_float, default=None, help="mean SMA altitude to hold [km]")
    g.add_argument("--hold-until", type=A.utc_date, default=None, metavar="DATE", help="stop holding at this UTC date "
                   "(default: until the propellant runs out)")
    g.add_argument("--cb-fixed", action="store_true", help="keep C_B constant as propellant burns "
                   "(default: C_B = Cd A / m follows the falling mass)")


_PROPULSION_FLAGS = ("thrust_n", "isp_s", "propellant_kg", "hold_sma_alt_km")


def propulsion_from_args(args):
    """A :class:`Propulsion` from the flags, or None when no thruster flag is given."""
    from leonid_core.dynamics.propulsion import Propulsion
    from leonid_core.timeutil import to_mjd

    given = [f for f in _PROPULSION_FLAGS if getattr(args, f) is not None]
    if not given and args.hold_until is None:
        return None
    missing = [f for f in _PROPULSION_FLAGS + ("mass_kg",) if getattr(args, f) is None]
    if missing:
        raise ValueError("propulsion needs " + ", ".join("--" + f.replace("_", "-") for f in missing))
    return Propulsion(thrust_n=args.thrust_n, isp_s=args.isp_s, wet_mass_kg=args.mass_kg,
                      propellant_kg=args.propellant_kg, hold_sma_alt_km=args.hold_sma_alt_km,
                      hold_until_mjd=float(to_mjd(args.hold_until)) if args.hold_until else float("inf"),
                      cb_tracks_mass=not args.cb_fixed)


def propulsion_json(res, i: int = 0) -> dict:
    """``delta_v_m_s``, ``propellant_used_kg``, ``hold_end_epoch`` of case ``i`` (null: still holding)."""
    import numpy as np

    from leonid_core.timeutil import mjd_to_iso

    p = res.propulsion
    end = float(p["hold_end_mjd"][i])
    return {"delta_v_m_s": float(p["delta_v_m_s"][i]), "propellant_used_kg": float(p["propellant_used_kg"][i]),
            "hold_end_epoch": mjd_to_iso(end) if np.isfinite(end) else None}


def _space_weather(args):
    from leonid_core.spaceweather.source import ConstantSpaceWeather

    if args.space_weather == "constant":
        return ConstantSpaceWeather(args.f107, args.ap)
    from leonid_core.io.spaceweather_files import latest_history
    from leonid_core.spaceweather.history import HistoricalSpaceWeather

    return HistoricalSpaceWeather(latest_history(args.space_weather_file))


def run(args) -> int:
    from pathlib import Path

    import numpy as np

    from leonid_core.constants import R_EARTH_KM
    from leonid_core.dynamics.propagator import MeanElements, propagate
    from leonid_core.timeutil import mjd_to_iso, to_mjd

    from leonid_core.errors import UsageError

    if args.apogee_km < args.perigee_km:
        raise UsageError(f"--apogee-km {args.apogee_km:g} is below --perigee-km {args.perigee_km:g}")
    if args.space_weather_file and args.space_weather != "historical":
        raise UsageError("--space-weather-file needs --space-weather historical")
    nid = None
    if args.discos:
        from leonid_core.catalog.discos import load_discos_cb
        from leonid_core.errors import InputDataError

        if not args.norad_ids or len(args.norad_ids) != 1:
            raise UsageError("--discos needs --norad-ids with one object")
        nid = args.norad_ids[0]
        try:
            args.cb = load_discos_cb(args.discos, norad_ids=[nid]).cb_m2_per_kg(nid)
        except KeyError as exc:
            raise InputDataError(str(exc.args[0])) from None
    elif args.norad_ids:
        raise UsageError("--norad-ids is only used with --discos")
    epoch = to_mjd(args.epoch)
    sma_alt = 0.5 * (args.perigee_km + args.apogee_km)
    if sma_alt <= args.threshold_km:
        return _already_below(args, epoch, sma_alt)
    sw = _space_weather(args)
    el = MeanElements.from_perigee_apogee(args.perigee_km, args.apogee_km, args.inc_deg,
                                          args.raan_deg, args.argp_deg)
    t0 = time.perf_counter()
    propulsion = propulsion_from_args(args)
    res = propagate(el, epoch, args.cb, sw, max_days=args.days, threshold_km=args.threshold_km,
                    record_history=bool(args.out), propulsion=propulsion)
    runtime = time.perf_counter() - t0
    deorbit = res.deorbit_mjd[0]
    out = {
        "epoch": mjd_to_iso(epoch),
        "space_weather": sw.description,
        "cb_m2_per_kg": args.cb,
        "cb_source": f"DISCOS ({args.discos}, NORAD {nid})" if args.discos else "given",
        "status": str(res.status[0]),
        "deorbit_epoch": None if not np.isfinite(deorbit) else mjd_to_iso(deorbit),
        "lifetime_days": None if not np.isfinite(deorbit) else float(deorbit - epoch),
        "final_epoch": mjd_to_iso(res.final_mjd[0]),
        "final_mean_sma_km": float(res.final_a_km[0]),
        "final_mean_sma_alt_km": float(res.final_a_km[0] - R_EARTH_KM),
        "final_e": float(res.final_e[0]),
        "n_steps": res.n_steps,
        "runtime_s": runtime,
    }
    if propulsion is not None:
        out["cb_m2_per_kg_basis"] = "wet mass; C_B fixed" if args.cb_fixed else "wet mass; C_B = Cd A / m follows the mass"
        out |= propulsion_json(res)
    if args.perigee_km < args.threshold_km:
        out["note"] = (f"the perigee ({args.perigee_km:g} km) is below the {args.threshold_km:g} km threshold; "
                       "deorbit is counted when the mean SMA altitude crosses it")
    if args.out:
        import pandas as pd

        from leonid_core.io.atomic import atomic_write_text

        h = res.history
        ok = np.isfinite(h["t_mjd"][:, 0])
        path = Path(args.out) / "history.csv"
        path.parent.mkdir(parents=True, exist_ok=True)
        atomic_write_text(path, pd.DataFrame({k: v[ok, 0] for k, v in h.items()}).to_csv(index=False))
        out["history_csv"] = str(path)
    _print(out, args.json)
    return 0


def _print(out: dict, as_json: bool) -> None:
    if as_json:
        print(json.dumps(out, indent=2))
    else:
        for k, v in out.items():
            print(f"{k:>22}: {v}")


def _already_below(args, epoch: float, sma_alt_km: float) -> int:
    """The orbit starts at or below the threshold: a result, not a propagation."""
    from leonid_core.timeutil import mjd_to_iso

    _print({"epoch": mjd_to_iso(epoch), "status": "already_below", "deorbit_epoch": mjd_to_iso(epoch),
            "lifetime_days": 0.0, "initial_mean_sma_alt_km": sma_alt_km, "threshold_km": args.threshold_km,
            "note": f"the mean SMA altitude {sma_alt_km:g} km is already at or below the {args.threshold_km:g} km "
                    "deorbit threshold: nothing to propagate"}, args.json)
    return 0
