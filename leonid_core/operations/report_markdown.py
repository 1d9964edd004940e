"""Markdown of the operators' reports: forecast of flying objects, compliance, mission design."""

from __future__ import annotations


def _pct(p) -> str:
    return "n/a" if p is None else f"{100 * p:.0f} %"


def forecast_markdown(summary: dict, figure: str | None = None) -> str:
    """The forecast report: the date, data ages and warnings, one row per object, exclusions."""
    fc = summary["forecasts"]
    lines = [f"# Deorbit forecast at {summary['at']}", ""]
    n_items = summary.get("n_objects", len(fc))
    lines.append(f"{len(fc)} of {n_items} object(s) forecast; deorbit = mean SMA altitude below 300 km; "
                 f"{fc[0]['n_cases'] if fc else 0} Monte Carlo cases each (drag scale and solar-flux dispersion"
                 + (f", d = {fc[0]['inputs']['dispersion']:g}" if fc and "dispersion" in fc[0].get("inputs", {}) else "")
                 + (f"; driver fluctuations: {fc[0]['inputs']['driver_fluctuations']}"
                    if fc and "driver_fluctuations" in fc[0].get("inputs", {}) else "")
                 + ").")
    lines.append("")
    for n in summary.get("notes", []):
        lines.append(f"- note: {n}")
    if summary.get("message"):
        lines += [f"**{summary['message']}**", ""]
    if fc:
        inp = fc[0]["inputs"]
        lines += [f"- space weather: observed ({inp['space_weather_file']}) to {inp['space_weather_last_observed']} "
                  f"({inp['space_weather_age_days']:.0f} days before the date), then MSFC issue {inp['msfc_issue']} "
                  f"(published {inp['msfc_issue_published']}, {inp['msfc_issue_age_days']:.0f} days before), "
                  "then the mean solar cycle", f"- C_B: {inp['cb_window']} of element sets up to the date", ""]
    if figure:
        lines += [f"![deorbit-date distributions]({figure})", ""]
    if fc:
        lines += ["| NORAD | element set (age d) | C_B ± σ [m²/kg] | p05 | p25 | p50 | p75 | p95 | P(1 y) | P(5 y) "
                  "| P(25 y) | warnings |", "|---|---|---|---|---|---|---|---|---|---|---|---|"]
        for f in fc:
            q = f["deorbit_quantiles"]
            i = f["inputs"]
            lines.append(
                f"| {f['norad_id']} | {i['element_set_epoch'][:16]} ({i['element_set_age_days']:.1f}) | "
                f"{f['cb_m2_per_kg']:.4f} ± "
                + (f"{f['cb_sigma_m2_per_kg']:.4f}" if f["cb_sigma_m2_per_kg"] is not None else f"? ({f['cb_source']})")
                + " | "
                + " | ".join(str(q[k] or "beyond") for k in ("p05", "p25", "p50", "p75", "p95"))
                + f" | {_pct(f['p_deorbit_within_1y'])} | {_pct(f['p_deorbit_within_5y'])} | "
                f"{_pct(f['p_deorbit_within_25y'])} | {'; '.join(f['warnings']) or '-'} |")
        lines.append("")
    ex = summary.get("excluded", [])
    if ex:
        lines += [f"## Not forecast ({len(ex)})", ""] + [f"- {e['item']}: {e['reason']}" for e in ex] + [""]
    return "\n".join(lines)


def _years(v, horizon) -> str:
    return f"> {horizon:g}" if v is None else f"{v:.2f}"


def design_markdown(out: dict, figure: str | None = None) -> str:
    """The mission-design sweep: one row per launch date (and the propellant sizing if run)."""
    o = out["orbit"]
    h = out["max_years"]
    lines = [f"# Lifetime against launch date: {o['perigee_km']:g} x {o['apogee_km']:g} km, {o['inc_deg']:g} deg", "",
             f"- C_B {out['cb_m2_per_kg']:.5f} m²/kg ({out['cb_source']}); {out['cases']} dispersed cases + nominal "
             f"per launch date, drag dispersion {out['dispersion']:g}; horizon {h:g} years",
             f"- space weather: {out['space_weather']}", "- lifetime: until the mean SMA altitude falls below 300 km",
             ""]
    if figure:
        lines += [f"![lifetime band]({figure})", ""]
    sized = any("propellant_sizing" in r for r in out["rows"])
    lines += ["| launch | p05 [y] | p50 [y] | p95 [y] | P(≤ 5 y) | P(≤ 25 y) |" + (" propellant [kg] |" if sized else ""),
              "|---|---|---|---|---|---|" + ("---|" if sized else "")]
    for r in out["rows"]:
        q = r["lifetime_years"]
        ps = r.get("propellant_sizing")
        lines.append(f"| {r['launch']} | {_years(q['p05'], h)} | {_years(q['p50'], h)} | {_years(q['p95'], h)} | "
                     f"{_pct(r['p_within_5y'])} | {_pct(r['p_within_25y'])} |"
                     + (f" {ps['propellant_kg']:.2f} |" if ps else ""))
    if sized:
        ps = out["rows"][0]["propellant_sizing"]
        lines += ["", f"Propellant: the {100 * ps['confidence']:.0f} % quantile over the cases of the propellant "
                  f"burnt holding a mean SMA altitude of {ps['hold_sma_alt_km']:g} km for {ps['hold_years']:g} years "
                  "(cases the thrust could not hold are counted in design.json)."]
    return "\n".join(lines) + "\n"


def compliance_markdown(rep: dict, figure: str | None = None) -> str:
    """The compliance report: verdict per rule, the distribution, the assumptions."""
    c = rep["compliance"]
    h = rep["max_years"]
    lines = [f"# Post-mission disposal compliance: {rep['subject']}", "",
             f"End of mission {rep['end_of_mission']}; verdicts at a confidence of {100 * c['confidence']:.0f} % "
             "(a rule is met when the probability of re-entry within its limit is at least that).", "",
             "| rule | limit | P(lifetime ≤ limit) | verdict |", "|---|---|---|---|"]
    for r in c["rules"]:
        lines.append(f"| {r['rule']} | {r['limit_years']:g} years | {_pct(r['probability'])} | **{r['verdict']}** |")
    q = c["lifetime_years"]
    lines += ["", f"Lifetime after end of mission: p05 {_years(q['p05'], h)} y, p50 {_years(q['p50'], h)} y, "
              f"p95 {_years(q['p95'], h)} y ({rep['n_cases']} cases, horizon {h:g} years).", ""]
    if figure:
        lines += [f"![lifetime distribution]({figure})", ""]
    lines += ["## Assumptions", ""] + [f"- {a}" for a in rep["assumptions"]]
    return "\n".join(lines) + "\n"
