"""The robustness study (issue 24; doc/robustness.md): the four laws of Section V on a real plant, with and without
the robust modifications, through the sweep engines (core/sim/sweep.py in process, core/sim/cluster.py on Dask).

Three sections, every cell law x condition x modification:
- `conditions`: the paper's runs ((47)/(48), 12 s at 0.1 ms, Table II) under each condition of CONDITIONS;
- `drift fig8 pair`: Fig. 8's non-PE training pair (doc/paper-notes.md#16) for DRIFT_DURATION s, learning all along,
  at the noise levels DRIFT_NOISE;
- `drift single sine`: doc/scenarios.md's example 1 (one sinusoid, joints in phase: not PE for the network, and
  rank 3 of 4 for the compact regressor (42)) likewise.
Per cell: the final and the worst relative error of the physical parameters (the worst over the second half of the
run, core/analysis/drift.py), the drift (slope of |est - true| / |true| over the second half), the RMS tracking error
of the true state over the last 2 s. The findings are checks on those numbers, stated whichever way they fall;
`documented` is what doc/robustness.md reports, so a change shows (`adaptive-pendulum robustness` exits 1).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..core.analysis.windows import time_key
from ..core.errors import BadInput
from ..core.laws.robust import MODIFICATIONS
from ..core.params.scenario import Scenario, scenario_spec
from ..core.sim import cluster, sweep
from .claims import Claim

LAWS = ("craig", "gas_compact", "gas_neural", "delta")
NOISE_LEVELS = (1e-5, 1e-4, 1e-3, 1e-2)
#: The study's gains of the modifications (doc/robustness.md); the projection box is +-50 % of the nominal 1.
GAINS = {"robust.sigma": 0.05, "robust.nu": 2.0, "robust.dead_zone": 0.02, "robust.lower": [0.5, 0.5, 0.5, 0.5],
         "robust.upper": [2.0, 2.0, 2.0, 2.0]}
FIG8_RATES = [1e-5, 5e-5, 1e-3, 1e-3, 1e-5, 5e-5, 1e-3, 1e-3]  # Fig. 8's delta rates (doc/paper-notes.md#5)


def noise(level: float) -> dict:
    """A noise level: level rad on the angles and level rad/s on the velocities."""
    return {"noise.angle_std": level, "noise.velocity_std": level} if level else {}


CONDITIONS: dict[str, dict] = {
    "ideal": {},
    "filtered acceleration": {"noise.acceleration": "filtered"},
    **{f"noise {lv:g}": noise(lv) for lv in NOISE_LEVELS},
    "saturation": {"saturation.torque": [80.0, 100.0]},
    "friction": {"friction.coulomb": [1.0, 1.0]},
    "sine gravity": {"pendulum.gravity_model": "sine"},
    "disturbance": {"disturbance.amplitude": [2.0, 2.0], "disturbance.frequency": [6.0, 6.0]},
}
CONDITION_TEXT = {"saturation": "80 and 100 N m, about 90 % of (47)/(48)'s peak torques",
                  "friction": "Coulomb 1 N m at each pivot", "disturbance": "2 N m sin(6 t) on each joint"}
QUICK_CONDITIONS = ("ideal", "filtered acceleration", "noise 0.0001", "noise 0.01", "sine gravity", "saturation")
DRIFT_NOISE = (0.0, 1e-4, 1e-3, 1e-2)
DRIFT_DURATION, QUICK_DRIFT_DURATION = 120.0, 40.0
DRIFT_TRAJECTORIES = {  # name: (scenario, overrides)
    "fig8 pair": ("paper_non_pe", {"trajectory.types": ["non_pe"], "trajectory.starts": [0.0],
                                   "learning_stop_time": -1.0}),
    "single sine": ("example_single_sine", {"delta.eta": FIG8_RATES}),
}
DRIFT_RATE = 1e-4  # |d(error)/dt| per s above which a run drifts (0.01 % of |true| per s: 1.2 % over 120 s)


@dataclass
class Section:
    name: str
    scenario: str
    duration: float
    points: list[dict]  # {"grid": {"law", "condition", "modification"}, "overrides": {...}}


def _point(law: str, condition: str, modification: str, over: dict) -> dict:
    return {"grid": {"law": law, "condition": condition, "modification": modification},
            "overrides": {"learning_law": law, **over, **GAINS, "robust.modification": modification}}


def sections(quick: bool = False) -> list[Section]:
    """The study's grid; quick: a subset of the same cells (and a shorter drift window) for the test suite."""
    out = []
    conds = QUICK_CONDITIONS if quick else tuple(CONDITIONS)
    pts = [_point(law, c, m, CONDITIONS[c]) for law in LAWS for c in conds for m in MODIFICATIONS
           if not quick or m == "none" or c == "ideal" or (c == "saturation" and m == "projection")]
    out.append(Section("conditions", "paper_gas_compact", 12.0, pts))
    duration = QUICK_DRIFT_DURATION if quick else DRIFT_DURATION
    for name, (scenario, over) in DRIFT_TRAJECTORIES.items():
        pts = []
        for law in LAWS:
            for lv in DRIFT_NOISE:
                for m in MODIFICATIONS:
                    if quick and not _quick_drift(name, law, lv, m):
                        continue
                    pts.append(_point(law, f"noise {lv:g}" if lv else "ideal", m,
                                      {**over, **noise(lv), "duration": duration}))
        out.append(Section(f"drift {name}", scenario, duration, pts))
    return out


def _quick_drift(trajectory: str, law: str, level: float, modification: str) -> bool:
    if trajectory == "fig8 pair":
        return level in (0.0, 1e-2) and (modification == "none" or (level and modification == "e_mod"
                                                                     and law in ("craig", "gas_compact")))
    if law == "craig":
        return level in (0.0, 1e-3, 1e-2) and (modification == "none" or level in (0.0, 1e-2))
    return law == "gas_compact" and level in (0.0, 1e-2) and modification == "none"


def _checked(sc: Scenario, points: list[dict]) -> None:
    for p in points:
        for key, value in p["overrides"].items():
            spec = scenario_spec(key)
            reason = "unknown parameter" if spec is None else spec.check(spec.coerce(value))
            if reason:
                raise BadInput(f"robustness cell {p['grid']}: {reason}")


def evaluate(secs: list[Section], *, workers: int | None = None, scheduler: str | None = None,
             progress=None) -> list[dict]:
    """One row (`summarize`) per cell of every section, in order, in process or on Dask as `sweep` runs."""
    total = sum(len(s.points) for s in secs)
    connection = cluster.connect(workers, scheduler) if workers or scheduler else None
    rows, done = [], 0
    try:
        for sec in secs:
            sc = Scenario.load(sec.scenario)
            _checked(sc, sec.points)
            tick = (lambda d, t, base=done: progress(base + d, total)) if progress else None
            if connection is not None:
                flat, _ = cluster.evaluate(sc, sec.points, progress=tick, connection=connection, monitors=False,
                                           close=False)
            else:
                flat = [sweep.flatten(m) for m in sweep.evaluate(sc, sec.points, progress=tick, monitors=False)]
            rows += [summarize(sec, p["grid"], r) for p, r in zip(sec.points, flat)]
            done += len(sec.points)
    finally:
        if connection is not None:
            connection[0].close()
            if connection[1] is not None:
                connection[1].close()
    return rows


def _physical(flat: dict, duration: float) -> dict[str, float | None]:
    """Each physical parameter's (and mapping's) relative error at the end (not the weights of (37))."""
    suffix = f".rel_error.{time_key(duration)}"
    return {k[:-len(suffix)]: v for k, v in flat.items()
            if k.endswith(suffix) and not (k.startswith("w") and k[1:3].isdigit())}


def summarize(sec: Section, grid: dict, flat: dict) -> dict:
    """The study's figures of one cell from its flat metrics row (sweep.flatten)."""
    final = _physical(flat, sec.duration)
    finite = [abs(v) for v in final.values() if v is not None and math.isfinite(v)]
    window = f"{time_key(sec.duration - 2.0)}-{time_key(sec.duration)}"
    rms = flat.get(f"tracking_rms_true.{window}.norm", flat.get(f"tracking_rms.{window}.norm"))
    return {"section": sec.name, **grid, "final_error": max(finite) if len(finite) == len(final) else None,
            "final": final, "worst_error": flat.get("drift.worst_rel_error"),
            "worst_parameter": flat.get("drift.worst_parameter"), "drift_rate": flat.get("drift.error_slope_per_s"),
            "norm_rate": flat.get("drift.norm_slope_per_s"), "error_start": flat.get("drift.error_start"),
            "error_end": flat.get("drift.error_end"), "rms": rms, "diverged_at_s": flat.get("diverged_at_s")}


# --- findings -----------------------------------------------------------------------------------------------

def cell(rows: list[dict], section: str, law: str, condition: str, modification: str = "none") -> dict | None:
    return next((r for r in rows if (r["section"], r["law"], r["condition"], r["modification"])
                 == (section, law, condition, modification)), None)


def _p(v) -> str:
    return "n/a" if v is None else f"{100 * v:.3g} %"


def _r(v) -> str:
    return "n/a" if v is None else f"{v:.2e}"


def _excess(rows, section: str, law: str, level: float, modification: str = "none") -> float | None:
    """The noise-induced drift: the drift rate at this noise level, less that of the same cell without noise where
    that one grows too (a modification's own pull toward est0 on an unexcited direction), else the rate itself (a
    noise-free run still converging is no credit)."""
    a = cell(rows, section, law, f"noise {level:g}", modification)
    b = cell(rows, section, law, "ideal", modification)
    if not a or not b or a["drift_rate"] is None or b["drift_rate"] is None:
        return None
    return a["drift_rate"] - max(b["drift_rate"], 0.0)


def _growth(rows, law: str, level: float) -> float | None:
    """How much the worst error (6-12 s) grows over the ideal plant's at this noise level, in absolute terms."""
    a, b = cell(rows, "conditions", law, f"noise {level:g}"), cell(rows, "conditions", law, "ideal")
    if not a or not b or a["worst_error"] is None or b["worst_error"] is None:
        return None
    return a["worst_error"] - b["worst_error"]


def _all(values) -> bool | None:
    values = list(values)
    return None if not values or any(v is None for v in values) else all(values)


def findings(rows: list[dict]) -> list[Claim]:
    """The study's findings (doc/robustness.md), each a check on the rows; None where a cell it needs is missing."""
    out: list[Claim] = []
    top = max(NOISE_LEVELS)
    g = {law: _growth(rows, law, top) for law in LAWS}
    known = all(g[x] is not None for x in ("craig", "gas_compact", "gas_neural"))
    out.append(Claim(
        "R.1", "Does the network's independence from the measured acceleration make it more robust to sensor noise "
        "than Craig's law?", f"at noise {top:g} on (47)/(48), Table II gains: the growth of the worst error over the "
        "ideal plant's larger for Craig (41) than for both GAS network laws (44), (45)",
        (g["craig"] > g["gas_compact"] and g["craig"] > g["gas_neural"]) if known else None,
        "worst-error growth: " + ", ".join(f"{law} +{_p(v)}" for law, v in g.items()), False))
    low = min(lv for lv in NOISE_LEVELS if lv >= 1e-4)
    ratio = {}
    for law in LAWS:
        a, b = cell(rows, "conditions", law, f"noise {low:g}"), cell(rows, "conditions", law, "ideal")
        ratio[law] = a["worst_error"] / b["worst_error"] if a and b and a["worst_error"] and b["worst_error"] else None
    ok = _all([ratio["delta"] is not None and ratio["delta"] > 2.0]
              + [None if ratio[x] is None else ratio[x] < 1.1 for x in ("craig", "gas_compact", "gas_neural")])
    out.append(Claim(
        "R.2", "The delta rule (46) and sensor noise", f"at noise {low:g}: the delta rule's worst error more than 2x "
        "its ideal one, every GAS law's and Craig's within 1.1x", ok,
        "worst error / ideal: " + ", ".join(f"{law} {'n/a' if v is None else f'{v:.3g}'}" for law, v in ratio.items())
        + " (eta = 0.1 is a per-sample step: each sample's noise enters the weights at full rate)", True))
    a, b = cell(rows, "conditions", "craig", "filtered acceleration"), cell(rows, "conditions", "craig", "ideal")
    out.append(Claim(
        "R.3", "What Craig's law pays for the acceleration a robot has", "no noise, the filtered difference of the "
        "velocity (50 Hz) for Craig's W (42): worst error within 1.2x the true acceleration's",
        None if not (a and b) else a["worst_error"] <= 1.2 * b["worst_error"],
        "n/a" if not (a and b) else f"worst error {_p(a['worst_error'])} (true acceleration {_p(b['worst_error'])})",
        True))
    fig8 = {(law, lv): _excess(rows, "drift fig8 pair", law, lv) for law in LAWS for lv in DRIFT_NOISE if lv}
    fig8 = {k: v for k, v in fig8.items() if v is not None}
    out.append(Claim(
        "R.4", "At what noise level do the pure laws drift on Fig. 8's non-PE pair?", "noise-induced drift (the "
        f"drift rate, less the noise-free run's where that grows too) below {DRIFT_RATE:g}/s for every law and "
        f"noise level up to {max(DRIFT_NOISE):g}", _all(v < DRIFT_RATE for v in fig8.values()) if fig8 else None,
        "largest noise-induced drift per law: " + ", ".join(
            f"{law} {_r(max((v for (x, _), v in fig8.items() if x == law), default=None))}/s" for law in LAWS)
        + " (the network's regressor is the desired trajectory: noise cannot reach its unexcited directions)", True))
    sine = {law: {lv: _excess(rows, "drift single sine", law, lv) for lv in DRIFT_NOISE if lv} for law in LAWS}
    onset = {law: next((lv for lv, v in sorted(s.items()) if v is not None and v > DRIFT_RATE), None)
             for law, s in sine.items()}
    c2, c3, s2 = sine["craig"].get(1e-2), sine["craig"].get(1e-3), sine["gas_compact"].get(1e-2)
    out.append(Claim(
        "R.5", "Drift where the compact regressor (42) is not PE (one sinusoid, joints in phase)", "Craig's "
        f"noise-induced drift above {DRIFT_RATE:g}/s at noise 0.01 and below it at 0.001; (44)'s below it at 0.01",
        None if None in (c2, c3, s2) else (c2 > DRIFT_RATE and c3 < DRIFT_RATE and s2 < DRIFT_RATE),
        f"Craig {_r(c3)}/s at 0.001, {_r(c2)}/s at 0.01; (44) {_r(s2)}/s at 0.01; first level that drifts: "
        + ", ".join(f"{law} {'none' if v is None else f'{v:g}'}" for law, v in onset.items())
        + " (Craig's W holds the measured, noisy signals)", True))
    none = _excess(rows, "drift single sine", "craig", 1e-2)
    expect = {"sigma": True, "e_mod": True, "projection": False, "dead_zone": True}
    for m in MODIFICATIONS[1:]:
        v = _excess(rows, "drift single sine", "craig", 1e-2, m)
        end = cell(rows, "drift single sine", "craig", "noise 0.01", m)
        out.append(Claim(
            f"R.6 {m}", f"Does {m} bound Craig's drift (one sinusoid, noise 0.01)?", "noise-induced drift below "
            f"{DRIFT_RATE:g}/s", None if v is None else v < DRIFT_RATE,
            f"drift {_r(v)}/s (none: {_r(none)}/s); k at the end {_p((end or {}).get('final', {}).get('k'))}",
            expect[m]))
    expect = {"sigma": False, "e_mod": True, "projection": True, "dead_zone": False}
    for m in MODIFICATIONS[1:]:
        pairs = {law: (cell(rows, "conditions", law, "ideal", m), cell(rows, "conditions", law, "ideal"))
                 for law in LAWS}
        ok = _all(None if not (a and b) else a["final_error"] <= 1.5 * b["final_error"] for a, b in pairs.values())
        out.append(Claim(
            f"R.7 {m}", f"What {m} costs in bias where the input is PE ((47)/(48), ideal plant)", "every law's final "
            "error within 1.5x the pure law's", ok, ", ".join(
                f"{law} {_p(a['final_error'])} (pure {_p(b['final_error'])})" for law, (a, b) in pairs.items()
                if a and b), expect[m]))
    lin = {law: (cell(rows, "conditions", law, "sine gravity"), cell(rows, "conditions", law, "ideal")) for law in LAWS}
    have = all(a and b for a, b in lin.values())
    out.append(Claim(
        "R.8", "What the linear model costs on the nonlinear pendulum (mgL sin theta, the paper's amplitudes)",
        "every law's final error above 10 % (the estimates absorb what the model lacks), and the RMS tracking error "
        "of (41) and (44) more than 100x the ideal plant's", None if not have else (
            all(a["final_error"] > 0.1 for a, _ in lin.values())
            and all(lin[x][0]["rms"] > 100 * lin[x][1]["rms"] for x in ("craig", "gas_compact"))),
        ", ".join(f"{law} final {_p(a['final_error'])}, RMS {_r(a['rms'])} rad (ideal {_r(b['rms'])})"
                  for law, (a, b) in lin.items() if a and b), True))
    pure = {law: cell(rows, "conditions", law, "saturation") for law in LAWS}
    proj = {law: cell(rows, "conditions", law, "saturation", "projection") for law in LAWS}
    have = all(pure.values()) and all(proj.values())
    out.append(Claim(
        "R.9", f"Torque saturation ({CONDITION_TEXT['saturation']}): do the laws wind up, and what bounds it?",
        "every pure law's final error above 100 %, and with projection every law's final error at most 100 % and its "
        "RMS tracking error below 0.05 rad", None if not have else (
            all(r["final_error"] > 1.0 for r in pure.values())
            and all(r["final_error"] <= 1.0 and r["rms"] < 0.05 for r in proj.values())),
        ", ".join(f"{law} final {_p(pure[law]['final_error'])}, RMS {_r(pure[law]['rms'])} rad; projection "
                  f"{_p(proj[law]['final_error'])}, {_r(proj[law]['rms'])} rad" for law in LAWS if pure[law] and
                  proj[law]), True))
    for rid, cond, bound in (("R.10", "friction", 1e-2), ("R.11", "disturbance", 2e-2)):
        pairs = {law: (cell(rows, "conditions", law, cond), cell(rows, "conditions", law, "ideal")) for law in LAWS}
        have = all(a and b for a, b in pairs.values())
        out.append(Claim(
            rid, f"{cond} ({CONDITION_TEXT[cond]}), which the linear model does not have", "every pure law stays "
            f"stable with an RMS tracking error below {bound:g} rad, its estimates more than 5 % off",
            None if not have else all(a["diverged_at_s"] is None and a["rms"] is not None and a["rms"] < bound
                                      and a["final_error"] > 0.05 for a, _ in pairs.values()),
            ", ".join(f"{law} final {_p(a['final_error'])} (ideal {_p(b['final_error'])}), RMS {_r(a['rms'])} rad"
                      for law, (a, b) in pairs.items() if a and b), True))
    pairs = {law: (cell(rows, "drift fig8 pair", law, f"noise {top:g}", "e_mod"),
                   cell(rows, "drift fig8 pair", law, f"noise {top:g}")) for law in ("craig", "gas_compact")}
    have = all(a and b for a, b in pairs.values())
    out.append(Claim(
        "R.12", "The e-modification's leakage under sensor noise", f"on Fig. 8's pair (PE for (41), (44)) at noise "
        f"{top:g}: e_mod's final error more than 10x the pure law's for (41) and (44) (the E_f it scales with is "
        "then mostly noise)",
        None if not have else all(a["final_error"] > 10 * b["final_error"] for a, b in pairs.values()),
        ", ".join(f"{law} e_mod {_p(a['final_error'])} (pure {_p(b['final_error'])})" for law, (a, b) in pairs.items()
                  if a and b), True))
    return out


def findings_table(found: list[Claim]) -> str:
    mark = {True: "yes", False: "no", None: "not run"}
    rows = ["| # | question | checked as | result | figures |", "|---|---|---|---|---|"]
    rows += [f"| {c.id} | {c.text} | {c.reading} | {mark[c.holds]} | {c.evidence} |" for c in found]
    return "\n".join(rows)


def cells_table(rows: list[dict], section: str) -> str:
    """One line per cell of a section: law, condition, modification and its figures."""
    out = ["| law | condition | modification | final max \\|rel. error\\| | worst (2nd half) | drift (1/s) | "
           "RMS \\|E\\| (rad) |", "|---|---|---|---|---|---|---|"]
    for r in rows:
        if r["section"] == section:
            worst = _p(r["worst_error"]) + (f" ({r['worst_parameter']})" if r["worst_parameter"] else "")
            div = f", diverged at {r['diverged_at_s']:g} s" if r["diverged_at_s"] is not None else ""
            out.append(f"| {r['law']} | {r['condition']} | {r['modification']} | {_p(r['final_error'])} | {worst} | "
                       f"{_r(r['drift_rate'])} | {_r(r['rms'])}{div} |")
    return "\n".join(out)


def report(rows: list[dict], found: list[Claim]) -> str:
    """robustness.md: the findings, then every section's cells."""
    parts = ["# Robustness study (doc/robustness.md)", "", findings_table(found)]
    for sec in dict.fromkeys(r["section"] for r in rows):
        parts += ["", f"## {sec}", "", cells_table(rows, sec)]
    return "\n".join(parts)
