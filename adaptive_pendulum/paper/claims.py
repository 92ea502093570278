"""Every claim of Sections IV-VI that a simulation can test, checked on every parameter and weight with the paper's
own gains (Table II), on the metrics of the five paper scenarios and on a few further offline runs.

Each claim quotes the paper, says how we read it as a check (the thresholds are our readings, not the paper's
numbers: doc/paper-notes.md#metrics) and reports the figures. A claim that does not hold with Table II's gains is a
finding, stated as such (`holds` False); `documented` is what the project found and documents in doc/claims.md, so a
change of any result is visible (`adaptive-pendulum paper` exits 1 when a result differs from it).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np
from ..core.analysis import metrics
from ..core.analysis.metrics import settling_time
from ..core.params.scenario import Scenario
from ..core.sim import tuner
from ..core.sim.experiment import Experiment

PAPER_SCENARIOS = ("paper_craig", "paper_gas_compact", "paper_gas_neural", "paper_delta", "paper_non_pe")
CONVERGING = PAPER_SCENARIOS[:3]
LAST = "10.0-12.0"
TRAIN, NOVEL = "5.0-6.283", "6.283-12.0"
PHYSICAL = ("I1", "I2", "b", "k")
DERIVATIVE = {1: ("w11", "w21"), 2: ("w12", "w22")}  # theta-dd_id and theta-d_1d - theta-d_2d inputs
POSITION = {1: ("w31", "w41"), 2: ("w32", "w42")}  # theta_1d, theta_2d inputs


@dataclass
class Claim:
    id: str
    text: str  # the paper's words
    reading: str  # how the simulation checks them
    holds: bool | None  # None: a scenario it needs was not run
    evidence: str
    documented: bool | None = None  # the project's documented finding

    def as_dict(self) -> dict:
        return asdict(self)


def _s(v) -> str:
    return "never" if v is None else f"{v:.2f}"


def _settles(m: dict, group: str, key: str = "settle_5pct_s") -> dict:
    return {n: e[key] for n, e in m.get(group, {}).items()}


def _within(settles: dict, t: float) -> bool:
    return all(v is not None and v <= t for v in settles.values())


def _fmt(settles: dict) -> str:
    return ", ".join(f"{n} {_s(v)}" for n, v in settles.items())


def _of(name: str, **overrides):
    """An offline run of a paper scenario with overrides, and its metrics."""

    run = Experiment.from_scenario(Scenario.load(name, overrides or None)).run()
    return run, metrics.of_run(run)


def _halving(run) -> dict:
    """Each weight's time to halve its initial error and stay below half (s; None: not within the run)."""

    ex = run.experiment
    e = np.abs(run.estimates - ex.law.true_estimates())
    return {n: settling_time(run.t, e[:, j] / e[0, j], 0.5) for j, n in enumerate(ex.law.labels)}


# --- on the five paper scenarios ------------------------------------------------------------------------------

def check(metrics: dict[str, dict]) -> list[Claim]:
    """The claims the five paper scenarios' metrics.json dicts (keyed by scenario name) can check."""
    out: list[Claim] = []
    have = {n: metrics.get(n) for n in PAPER_SCENARIOS}
    for name in CONVERGING:
        m = have[name]
        s5 = m["parameters"]["I1"]["settle_5pct_s"] if m else None
        out.append(Claim(f"V.1 {name}", "In every case except the neural network with delta rule learning, the "
                         "inertia parameter converges within approximately 4 s (Figs. 5, 6)",
                         "I1 within 5 % by 4 s and for the rest of the run", None if m is None else
                         (s5 is not None and s5 <= 4.0), "not run" if m is None else f"I1 5 % settle {_s(s5)} s",
                         True))
    for name in CONVERGING:
        m = have[name]
        groups = ("parameters", "weights") if m and "weights" in m else ("parameters",)
        settles = {k: v for g in groups for k, v in _settles(m or {}, g).items()}
        out.append(Claim(f"V.2 {name}", "Only the result for inertia estimate I1 is given since the behavior for "
                         "the other parameters is similar", "every parameter (each weight of (45) and each mapping "
                         "(37)) within 5 % by 4 s and staying", None if m is None else _within(settles, 4.0),
                         "not run" if m is None else "5 % settle (s): " + _fmt(settles), name != "paper_gas_neural"))
    a, b = have["paper_gas_compact"], have["paper_gas_neural"]
    if a and b:
        sa, sb = _settles(a, "parameters"), _settles(b, "parameters")
        pairs = {p: (sa[p], max((v for k, v in sb.items() if k.split("(")[0] == p),
                                key=lambda v: math.inf if v is None else v)) for p in PHYSICAL}
        similar = all(x is not None and y is not None and max(x, y) <= 2 * min(x, y) for x, y in pairs.values())
        out.append(Claim("V.3", "Whether the GAS adaptation law is used with the parameter error vector of (44) or "
                         "(45), the parameter convergence is similar", "each physical parameter's 5 % settling "
                         "time under (44) within 2x that under (45) (its slowest mapping)", similar,
                         "5 % settle (44) / (45) (s): " + ", ".join(f"{p} {_s(x)} / {_s(y)}"
                                                                   for p, (x, y) in pairs.items()), False))
        for band, key in (("2 %", "settle_2pct_s"), ("5 %", "settle_5pct_s")):
            sa, sb = _settles(a, "parameters", key), _settles(b, "parameters", key)
            worst = {p: max((v for k, v in sb.items() if k.split("(")[0] == p),
                            key=lambda v: math.inf if v is None else v) for p in PHYSICAL}
            ok = all(sa[p] is not None and (worst[p] is None or sa[p] <= worst[p]) for p in PHYSICAL)
            out.append(Claim(f"V.4 {band}", "somewhat faster convergence is achieved for the parameter error vector "
                             "associated with the adaptive controller (Fig. 6(a)) compared to the conventional "
                             "scheme (Fig. 6(b))", f"every physical parameter reaches {band} under (44) no later "
                             "than under (45) (its slowest mapping)", ok,
                             f"{band} settle (44) / (45) (s): " + ", ".join(f"{p} {_s(sa[p])} / {_s(worst[p])}"
                                                                           for p in PHYSICAL), band == "2 %"))
    d = have["paper_delta"]
    if d and all(have[n] for n in CONVERGING):
        s2 = d["parameters"]["I1"]["settle_2pct_s"]
        others = {n: have[n]["parameters"]["I1"]["max_abs_rel_error"][LAST] for n in CONVERGING}
        ok = (s2 is None or s2 > d["duration"] - 2.0) and all(v is not None and v <= 0.01 for v in others.values())
        out.append(Claim("V.5", "The inertia parameter estimate for the neural network with conventional delta "
                         "rule learning fails to converge within the 12 s shown in Fig. 7",
                         "delta's I1 leaves the 2 % band in the last 2 s; the other three laws stay within 1 %", ok,
                         f"delta I1 2 % settle {_s(s2)} s; max |I1 error| in {LAST} s: "
                         + ", ".join(f"{n} {100 * v:.2f} %" for n, v in others.items()), True))
        s2 = _settles(d, "parameters", "settle_2pct_s")
        out.append(Claim("V.5 every parameter", "the neural network with delta rule learning takes longer to converge",
                         "no physical parameter mapping of delta is within 2 % before the last 2 s",
                         all(v is None or v > d["duration"] - 2.0 for v in s2.values()),
                         "delta 2 % settle (s): " + _fmt(s2), True))
    if all(have[n] for n in PAPER_SCENARIOS[:4]):
        worst = {n: max(e["max_abs_rel_error"][LAST] for e in have[n]["parameters"].values())
                 for n in PAPER_SCENARIOS[:4]}
        out.append(Claim("VI.1", "Using the persistently exciting trajectories given by (47) and (48) results in "
                         "parameter estimates that converge to their appropriate values, as seen in Figs. 5-7",
                         "every parameter mapping within 2 % over the last 2 s, for each of the four laws",
                         all(v <= 0.02 for v in worst.values()),
                         f"largest |error| in {LAST} s: "
                         + ", ".join(f"{n} {100 * v:.2f} %" for n, v in worst.items()), False))
    for name in ("paper_gas_compact", "paper_gas_neural"):
        m = have[name]
        if m and m.get("lyapunov"):
            lv = m["lyapunov"]
            out.append(Claim(f"VI.2 {name}", "dV/dt = -X^T Q X (26), which is nonpositive",
                             "V of (20) along the sampled run (0.1 ms, zero-order hold) never rises from one sample "
                             "to the next", lv["increases"] == 0,
                             f"V rises at {lv['increases']} of {m['samples'] - 1} steps, by at most "
                             f"{lv['max_increase']:.2g} (V(0) is 0.12-0.24; the rises come once V is below 1e-3 V(0), "
                             "at the floor the hold's bias sets, doc/paper-notes.md#17)", False))
    f = have["paper_non_pe"]
    if f:
        e5 = f["parameters"]["I1"]["rel_error"].get("5.0")
        out.append(Claim("VI.3 Fig. 8(b)", "However, the parameter error converges to a nonzero value",
                         "|I1 error| at 5 s (learning stops) above 5 %", e5 is not None and abs(e5) > 0.05,
                         f"I1 error at 5 s {100 * e5:.1f} %" if e5 is not None else "no 5.0 s value", True))
        rms = f["tracking_rms"]
        ratio = rms[NOVEL]["norm"] / rms[TRAIN]["norm"] if TRAIN in rms and NOVEL in rms else None
        out.append(Claim("VI.4 Fig. 8(c)", "From 5-6.28 s, the trajectory error remains close to zero ... After "
                         "6.28 s ... the erroneous parameter estimates result in significant trajectory error",
                         "RMS |E| on [2 pi, 12] s at least 10x that on [5, 2 pi) s, learning off",
                         ratio is not None and ratio >= 10,
                         f"RMS |E| {NOVEL} s / {TRAIN} s = {ratio:.1f}" if ratio else "windows missing", True))
        exc = (f.get("excitation") or {}).get("windows", {})
        pe = ((d or {}).get("excitation") or {}).get("windows", {}).get(LAST)
        train = exc.get("0.0-5.0")
        if train and pe:
            ratio = pe["min_eigenvalue"] / max(abs(train["min_eigenvalue"]), 1e-300)
            out.append(Claim("VI.5 (50)", "θ1d(t) = 1 - cos 2t and θ2d(t) = sin 2t, which are clearly not "
                             "persistently exciting for this system",
                             "the smallest eigenvalue of (50) over the training window, per neuron of (38), is at "
                             "least 1e6 times below that on (47)/(48)", ratio >= 1e6,
                             f"min eigenvalue (rho {f['excitation']['rho_s']} s): 0-5 s {train['min_eigenvalue']:.1e}, "
                             f"(47)/(48) {pe['min_eigenvalue']:.3g}; least excited "
                             + ", ".join(f"{n} {v:+.2f}" for n, v in train["least_excited"].items() if abs(v) > 0.01),
                             True))
    return out


# --- further offline runs -------------------------------------------------------------------------------------

def check_more() -> list[Claim]:
    """The claims that need runs beyond the five scenarios (offline core, 12 s at 0.1 ms unless stated)."""
    out: list[Claim] = []
    delta, md = _of("paper_delta")
    gas, mg = _of("paper_gas_neural")

    # IV: (45) is the delta rule with per-input gains: eta Kd / dt = gamma / I_i, psi = Kp / Kd
    g = [0.1 * 10.0 * 1.33 / 1e-4] * 8
    mapped, _ = _of("paper_gas_neural", **{"gas_neural.gamma": g, "psi": [2.5, 2.5]})
    diff = float(np.max(np.abs(mapped.estimates - delta.estimates)))
    out.append(Claim("IV.1", "the use of the PD controller output as training signal in the delta rule plays the "
                     "same role as the filtered error in the GAS adaptation law ... (45) can be viewed as a modified "
                     "delta rule", "(45) with gamma_ji = eta Kd I_i / dt and psi = Kp / Kd gives the delta rule's "
                     "run (Table II eta = 0.1)", diff < 1e-9, f"largest estimate difference over 12 s {diff:.1e}",
                     True))

    fine, mf = _of("paper_gas_neural", dt=5e-5)
    a, b = _settles(mg, "weights"), _settles(mf, "weights")
    rel = max(abs(a[n] - b[n]) / a[n] for n in a if a[n])
    out.append(Claim("IV.2", "In contrast to delta rule learning, the rate of weight adaptation [of (39)] is "
                     "unaffected by the time step", "(45) at dt = 0.05 ms and 0.1 ms: every weight's 5 % settling "
                     "time within 1 %", rel <= 0.01, f"largest relative difference {100 * rel:.2f} %", True))

    same_rate, _ = _of("paper_delta", dt=5e-5, **{"delta.eta": [0.05] * 8})
    same_step, _ = _of("paper_delta", dt=5e-5)
    dev = {n: float(np.mean(np.abs(r.estimates[::2][:delta.t.size] - delta.estimates)))
           for n, r in (("rate", same_rate), ("step", same_step))}
    out.append(Claim("IV.3", "the time step Δt scales the learning rate η_i. Thus, η_i must be adjusted to "
                     "maintain the same weight adaptation rate if the corresponding time step Δt is changed",
                     "delta at 0.05 ms: with eta = 0.05 (eta / dt kept) the weights follow the 0.1 ms run more "
                     "closely than with eta = 0.1 (the per-sample step kept)", dev["rate"] < 0.5 * dev["step"],
                     f"mean |weight difference| from the 0.1 ms run over 12 s: eta 0.05 {dev['rate']:.4f}, eta 0.1 "
                     f"{dev['step']:.4f} (not the same run: the delta rule's high-gain loop depends on the sampling, "
                     "#13)", True))

    runs = {f: _of("paper_gas_neural", **{"gas_neural.gamma": [1.0, 5.0 * f, 100.0, 50.0, 1.0, 5.0, 50.0, 100.0]})[1]
            for f in (0.5, 2.0)}
    w21 = {f: m["weights"]["w21"]["settle_5pct_s"] for f, m in runs.items()}
    base = mg["weights"]["w21"]["settle_5pct_s"]
    out.append(Claim("IV.4", "the GAS algorithm allows different convergence rates for different parameters",
                     "in (45), doubling gamma_21 makes w21 converge faster and halving it slower",
                     w21[2.0] is not None and w21[2.0] < base < (w21[0.5] or math.inf),
                     f"w21 5 % settle: gamma_21 x0.5 {_s(w21[0.5])} s, Table II {_s(base)} s, x2 {_s(w21[2.0])} s "
                     "(a larger gain is not a faster rate: neuron 1's weights are coupled through its inputs)",
                     False))

    stable = md["diverged_at_s"] is None and md["tracking_rms"][LAST]["norm"] < 1e-3
    long, ml = _of("paper_delta", duration=60.0)
    s2 = _settles(ml, "parameters", "settle_2pct_s")
    out.append(Claim("IV.5", "The Lyapunov approach suggests that the delta rule can indeed provide stable "
                     "performance and give convergence to appropriate parameter values",
                     "delta, Table II: no divergence, RMS |E| < 1e-3 rad over 10-12 s, and every parameter mapping "
                     "within 2 % within 60 s", stable and _within(s2, 60.0),
                     f"stable: {stable} (RMS {md['tracking_rms'][LAST]['norm']:.1e} rad); 2 % settle in a 60 s run "
                     "(s): " + _fmt(s2), False))

    slow, ms = _of("paper_delta", **{"delta.eta": [0.01] * 8})
    i1 = (md["parameters"]["I1"]["max_abs_rel_error"][LAST], ms["parameters"]["I1"]["max_abs_rel_error"][LAST])
    k = {n: (md["parameters"][n]["rel_error"]["12.0"], ms["parameters"][n]["rel_error"]["12.0"])
         for n in md["parameters"] if n.startswith("k")}
    out.append(Claim("V.6", "Better inertia parameter convergence could be obtained at the expense of dramatically "
                     "longer convergence times for the stiffness parameter", "delta with eta = 0.01 instead of 0.1: "
                     "max |I1 error| over 10-12 s lower", i1[1] < i1[0],
                     f"max |I1 error| 10-12 s: eta 0.1 {100 * i1[0]:.2f} %, eta 0.01 {100 * i1[1]:.2f} %; k error at "
                     "12 s: " + ", ".join(f"{n} {100 * x:+.1f} % / {100 * y:+.1f} %" for n, (x, y) in k.items()),
                     False))

    t50 = _halving(delta)
    faster = {i: all(t50[d] is not None and all(t50[p] is None or t50[d] <= 0.8 * t50[p] for p in POSITION[i])
                     for d in DERIVATIVE[i]) for i in (1, 2)}
    out.append(Claim("V.7", "In this example, the weights corresponding to derivatives of the input converge "
                     "significantly faster than those corresponding to the input alone",
                     "delta, Table II: in each neuron, each derivative weight (w1i, w2i) halves its initial error "
                     "in at most 0.8x the time of each position weight (w3i, w4i)", all(faster.values()),
                     "time to halve the error (s): " + _fmt(t50) + f"; neuron 1 {faster[1]}, neuron 2 {faster[2]}",
                     False))

    tv = {eta: np.sum(np.abs(np.diff(r.estimates[r.t >= 10.0 - 1e-9][:, [0, 4]], axis=0)), axis=0)
          for eta, r in ((0.1, delta), (0.01, slow))}
    out.append(Claim("V.8", "If the gain is increased to speed up learning of the slow parameters, the fast "
                     "parameters begin to exhibit highly erratic adaptation, as shown in Fig. 7",
                     "total variation of the fast weights w11, w12 over 10-12 s larger at eta = 0.1 than at 0.01",
                     bool(np.all(tv[0.1] > tv[0.01])),
                     f"total variation w11, w12: eta 0.1 {tv[0.1][0]:.1f}, {tv[0.1][1]:.1f}; eta 0.01 "
                     f"{tv[0.01][0]:.1f}, {tv[0.01][1]:.1f} (kg m^2 over 2 s)", True))

    out += tuned_claims(mg)

    nn, mn = _of("paper_non_pe", learning_law="gas_neural", learning_stop_time=-1.0,
                 **{"trajectory.types": ["non_pe"], "trajectory.starts": [0.0]})
    e = np.linalg.norm(nn.desired[:, 0:2] - nn.state[:, 0:2], axis=1)
    first, last = (math.sqrt(float(np.mean(e[(nn.t >= a) & (nn.t < a + 1.0)] ** 2))) for a in (0.0, 11.0))
    wrong = {n: v["rel_error"]["12.0"] for n, v in mn["weights"].items()}
    out.append(Claim("VI.6", "The adaptation law of (25) ... only ensures that the error between desired and actual "
                     "trajectory will eventually go to zero. It does not guarantee that the final parameter "
                     "estimates actually converge", "(45) trained 12 s on Fig. 8's non-PE pair: RMS |E| over the "
                     "last second below a tenth of the first second's, while a weight is still more than 20 % off",
                     last < 0.1 * first and max(abs(v) for v in wrong.values()) > 0.2,
                     f"RMS |E| 0-1 s {first:.3g} rad, 11-12 s {last:.3g} rad; weight errors at 12 s: "
                     + ", ".join(f"{n} {100 * v:+.0f} %" for n, v in wrong.items()), True))

    _, mc = _of("paper_non_pe", learning_law="gas_compact")
    w = mc["excitation"]["windows"]["0.0-5.0"]["min_eigenvalue"]
    pe = _of("paper_gas_compact")[1]["excitation"]["windows"][LAST]["min_eigenvalue"]
    out.append(Claim("VI.5 (44)", "θ1d(t) = 1 - cos 2t and θ2d(t) = sin 2t, which are clearly not persistently "
                     "exciting for this system", "the same check for the compact regressor W_d (42) of (44): the "
                     "smallest eigenvalue over the training window at least 1e6 times below that on (47)/(48)",
                     pe / max(abs(w), 1e-300) >= 1e6,
                     f"min eigenvalue 0-5 s {w:.3g}, (47)/(48) {pe:.3g}: the non-PE pair excites all four directions "
                     "of (44) (its 2 spectral lines plus the offset span them; (38) has 4 inputs per neuron on 3 "
                     "lines)", False))
    return out


TUNED = {"gas_neural": "tuned_gas_neural", "delta": "tuned_delta"}


def tuned_claims(mg: dict) -> list[Claim]:
    """(45)'s 'same fast rate' with Table II and with the tuner's gains (config/tuned_*.yaml, `tune`)."""

    out = []
    t90 = {}
    for name in ("paper_gas_neural", TUNED["gas_neural"]):
        run = Experiment.from_scenario(Scenario.load(name)).run()
        t90[name] = tuner.convergence(run)
    table, tuned = t90["paper_gas_neural"], t90[TUNED["gas_neural"]]
    for label, c, documented in (("Table II", table, False), ("tuned", tuned, False)):
        out.append(Claim(f"V.9 {label}", "it allows each of the parameter rate gains to be so adjusted that all "
                         "parameters converge at the same fast rate (Fig. 6(b))",
                         f"(45) with {'Table II gains' if label == 'Table II' else 'config/tuned_gas_neural.yaml'}: "
                         "every weight within 2 % by 4 s and staying, slowest t90 <= 2x the fastest", c.met,
                         "2 % settle (s): " + _fmt(dict(zip(c.labels, c.settle))) + "; t90 spread "
                         + ("inf" if math.isinf(c.spread) else f"{c.spread:.2f}"), documented))
    run = Experiment.from_scenario(Scenario.load(TUNED["delta"])).run()
    c = tuner.convergence(run)
    out.append(Claim("V.10", "The major reason that the neural network with delta rule learning takes longer to "
                     "converge is that individual parameter adaptation rates cannot be independently set",
                     "delta with per-input eta (config/tuned_delta.yaml, from `tune`): every weight within 2 % "
                     "before the end of the 12 s run, where Table II's one eta leaves 5 of the 8 outside",
                     _within(dict(zip(c.labels, c.settle)), 12.0),
                     "2 % settle (s): " + _fmt(dict(zip(c.labels, c.settle))) + " (not by 4 s: the tuner's best)",
                     True))
    return out


def check_all(metrics: dict[str, dict]) -> list[Claim]:
    return check(metrics) + check_more()


def table(claims: list[Claim]) -> str:
    mark = {True: "holds", False: "DOES NOT HOLD", None: "not run"}
    rows = ["| # | the paper | checked as | result | figures |", "|---|---|---|---|---|"]
    rows += [f"| {c.id} | {c.text} | {c.reading} | {mark[c.holds]} | {c.evidence} |" for c in claims]
    return "\n".join(rows)
