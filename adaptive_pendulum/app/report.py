"""The convergence table printed by simulate, run and analyze (from a metrics.json dict)."""

from __future__ import annotations


def _pct(v) -> str:
    return "      -" if v is None else f"{100.0 * v:+7.2f}"


def _f(v, fmt: str) -> str:
    return "-" if v is None else format(v, fmt)


def _s(v) -> str:
    return "  never" if v is None else f"{v:7.3f}"


def table(m: dict) -> str:
    times = list(next(iter(m["parameters"].values()))["rel_error"])
    # every column starts with a space: a large value widens its column, it never runs into the next one
    head = f"{'parameter':<12} {'true':>9} {'final':>11}" + "".join(f" {'err@' + t + 's %':>11}" for t in times)
    head += f" {'2% at s':>8} {'5% at s':>8}"
    lines = [f"scenario {m['scenario']}  law {m['law']}  dt {m['dt']:g} s  duration {m['duration']:g} s  "
             f"samples {m.get('samples', '?')}"]
    if m.get("diverged_at_s") is not None:
        lines.append(f"DIVERGED at t = {m['diverged_at_s']:.4f} s")
    if m.get("stopped_early"):
        lines.append(f"STOPPED EARLY at t = {m['stopped_early']['at_s']:.4f} s: {m['stopped_early']['reason']}")
    lines += [head, "-" * len(head)]
    for group in ("parameters", "weights"):
        if group == "weights" and group in m:
            lines.append("weights (each against its own true value (37)):")
        for name, e in m.get(group, {}).items():
            row = (f"{name:<12} {e['true']:>9.4f} {_f(e['final'], '.5f'):>11}"
                   + "".join(f" {_pct(e['rel_error'][t]):>11}" for t in times))
            lines.append(row + f" {_s(e['settle_2pct_s']):>8} {_s(e['settle_5pct_s']):>8}")
    lines.append("RMS tracking error (rad):")
    for w, r in m["tracking_rms"].items():
        lines.append(f"  [{w}] s   " + ("not covered by the run" if r is None else
                                        f"E1 {r['E1']:.3e}   E2 {r['E2']:.3e}   |E| {r['norm']:.3e}"))
    tt = m.get("tracking_rms_true")
    if tt:
        lines.append("RMS tracking error of the true state (rad; the rows above use the measured one):")
        for w, r in tt.items():
            lines.append(f"  [{w}] s   " + ("not covered by the run" if r is None else
                                            f"E1 {r['E1']:.3e}   E2 {r['E2']:.3e}   |E| {r['norm']:.3e}"))
    dr = m.get("drift")
    if dr:
        lines.append(f"drift over [{dr['window']}] s: |est| {dr['norm_start']:.5g} -> {dr['norm_end']:.5g} "
                     f"({dr['norm_slope_per_s']:+.2e}/s), |est - true|/|true| {dr['error_start']:.3e} -> "
                     f"{dr['error_end']:.3e} ({dr['error_slope_per_s']:+.2e}/s)"
                     + (f", worst {100 * dr['worst_rel_error']:.3g} % ({dr['worst_parameter']})"
                        if "worst_rel_error" in dr else ""))
    exc = m.get("excitation")
    if exc:
        lines.append(f"persistent excitation (50), rho {exc['rho_s']:g} s: smallest eigenvalue, least-excited "
                     "direction:")
        for w, e in exc["windows"].items():
            lines.append(f"  [{w}] s   " + ("not covered by the run" if e is None else
                                            f"{e['min_eigenvalue']:10.3e}   " + ", ".join(
                                                f"{n} {v:+.2f}" for n, v in e["least_excited"].items()
                                                if abs(v) >= 0.05)))
    lv = m.get("lyapunov")
    if lv:
        lines.append(f"Lyapunov V (20), a simulation diagnostic (true parameters): rises at {lv['increases']} steps "
                     f"of the sampled run, by at most {lv['max_increase']:.3g}")
    lines += timing_lines(m)
    segs = m.get("segments") or []
    if len(segs) > 1:
        lines.append("segments:")
        for s in segs:
            end = ", ".join(f"{k} {_pct(v['rel_error_end']).strip()} %" for k, v in s["estimates"].items())
            lines.append(f"  {s['start_s']:8.4f} - {s['end_s']:8.4f} s  {s['law']:<12} learning "
                         f"{'on ' if s['learning_enabled'] else 'off'}  error at its end: {end}")
    return "\n".join(lines)


def _ms(v) -> str:
    return "-" if v is None else f"{1e3 * v:.3f}"


def timing_lines(m: dict) -> list[str]:
    """How a graph run ran (metrics.json "timing" and "events"): late and missed contributions, latency, jitter,
    overload, stalls; nothing for an offline run."""
    t, ev, out = m.get("timing"), m.get("events") or {}, []
    if t:
        lat, jit = t.get("latency_s") or {}, t.get("jitter_s") or {}
        out.append(f"timing ({t['sync']}): {t['ticks']} ticks; late " + ", ".join(f"{k} {v}" for k, v in
                   t["late"].items()) + "; missed " + ", ".join(f"{k} {v}" for k, v in t["missed"].items()))
        out.append(f"  loop latency p50 {_ms(lat.get('p50'))} ms, p99 {_ms(lat.get('p99'))} ms, max "
                   f"{_ms(lat.get('max'))} ms" + (f"; release jitter p99 {_ms(jit.get('p99'))} ms" if jit else ""))
    o = ev.get("overload")
    if o:
        out.append(f"OVERLOAD: {o['seconds']} s with more late or missed contributions than allowed, first at t = "
                   f"{o['first']['at_s']:.3f} s ({100 * o['first']['late_fraction']:.0f} %), worst "
                   f"{100 * o['worst_late_fraction']:.0f} %: a result under overload is not the law's")
    st = ev.get("stalls")
    if st:
        who = sorted({w for s in st["stalls"] for w in s["waiting_for"]})
        out.append(f"stalls: {st['count']} waits over 0.25 s, {st['total_s']:.2f} s in all, for {', '.join(who)}")
    return out  # the other events: analyze's "event ..." lines
