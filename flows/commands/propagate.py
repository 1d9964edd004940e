"""``leonid propagate``: one semianalytic propagation from mean perigee/apogee elements."""

from __future__ import annotations

import json
import time


def register(sub) -> None:
    p = sub.add_parser(
        "propagate",
        help="propagate mean elements with J2 + drag until the 300 km crossing",
        description="Propagate MEAN elements (perigee/apogee altitudes above 6378.137 km) "
        "with the semianalytic J2 + NRLMSISE-00 drag propagator.",
    )
    p.add_argument("--perigee-km", type=float, required=True, help="mean perigee altitude [km]")
    p.add_argument("--apogee-km", type=float, required=True, help="mean apogee altitude [km]")
    p.add_argument("--inc-deg", type=float, required=True, help="inclination [deg]")
    p.add_argument("--raan-deg", type=float, default=0.0, help="RAAN [deg] (default 0)")
    p.add_argument("--argp-deg", type=float, default=0.0, help="argument of perigee [deg] (default 0)")
    cb = p.add_mutually_exclusive_group(required=True)
    cb.add_argument("--cb", type=float, help="ballistic coefficient Cd*A/m [m^2/kg]")
    cb.add_argument("--discos", metavar="FILE", help="take C_B = 2.2 xSectAvg/mass of --norad-id from this "
                    "DISCOS object table (Parquet/CSV, the DRAMA/DAS-style input)")
    p.add_argument("--norad-id", type=int, default=None, help="object for --discos")
    p.add_argument("--epoch", required=True, help="UTC epoch of the elements, ISO date/time")
    p.add_argument("--days", type=float, default=50 * 365.25, help="maximum duration [days]")
    p.add_argument("--threshold-km", type=float, default=300.0, help="deorbit mean SMA altitude [km]")
    p.add_argument("--space-weather", choices=["constant", "historical"], default="constant",
                   help="constant (--f107/--ap) or the observed history (--space-weather-file, else the newest observed of cached and packaged files)")
    p.add_argument("--f107", type=float, default=150.0, help="constant F10.7 (daily and 81-day) [sfu]")
    p.add_argument("--ap", type=float, default=4.0, help="constant Ap")
    p.add_argument("--space-weather-file", default=None, help="space-weather file for 'historical'")
    p.add_argument("--history-csv", default=None, help="write the element history to this CSV")
    add_propulsion_arguments(p)
    p.add_argument("--json", action="store_true", help="print JSON")
    p.set_defaults(func=run)


def add_propulsion_arguments(p) -> None:
    """The propulsion flags (shared with ``leonid design``); all or none of them."""
    g = p.add_argument_group("propulsive orbit control (hold a mean SMA altitude; leonid_core.dynamics.propulsion)")
    g.add_argument("--mass-kg", type=float, default=None, help="wet mass at the epoch [kg]")
    g.add_argument("--thrust-n", type=float, default=None, help="thrust [N]")
    g.add_argument("--isp-s", type=float, default=None, help="specific impulse [s]")
    g.add_argument("--propellant-kg", type=float, default=None, help="propellant at the epoch [kg]")
    g.add_argument("--hold-sma-alt-km", type=float, default=None, help="mean SMA altitude to hold [km]")
    g.add_argument("--hold-until", default=None, metavar="DATE", help="stop holding at this UTC date "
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
    import numpy as np

    from leonid_core.constants import R_EARTH_KM
    from leonid_core.dynamics.propagator import MeanElements, propagate
    from leonid_core.timeutil import mjd_to_iso, to_mjd

    if args.discos:
        from leonid_core.catalog.discos import load_discos_cb

        if args.norad_id is None:
            raise ValueError("--discos needs --norad-id")
        try:
            args.cb = load_discos_cb(args.discos, norad_ids=[args.norad_id]).cb_m2_per_kg(args.norad_id)
        except KeyError as exc:
            raise ValueError(str(exc.args[0])) from None
    sw = _space_weather(args)
    el = MeanElements.from_perigee_apogee(args.perigee_km, args.apogee_km, args.inc_deg,
                                          args.raan_deg, args.argp_deg)
    epoch = to_mjd(args.epoch)
    t0 = time.perf_counter()
    propulsion = propulsion_from_args(args)
    res = propagate(el, epoch, args.cb, sw, max_days=args.days, threshold_km=args.threshold_km,
                    record_history=bool(args.history_csv), propulsion=propulsion)
    runtime = time.perf_counter() - t0
    deorbit = res.deorbit_mjd[0]
    out = {
        "epoch": mjd_to_iso(epoch),
        "space_weather": sw.description,
        "cb_m2_per_kg": args.cb,
        "cb_source": f"DISCOS ({args.discos}, NORAD {args.norad_id})" if args.discos else "given",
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
    if args.history_csv:
        import pandas as pd

        h = res.history
        ok = np.isfinite(h["t_mjd"][:, 0])
        pd.DataFrame({k: v[ok, 0] for k, v in h.items()}).to_csv(args.history_csv, index=False)
        out["history_csv"] = args.history_csv
    if args.json:
        print(json.dumps(out, indent=2))
    else:
        for k, v in out.items():
            print(f"{k:>22}: {v}")
    return 0
