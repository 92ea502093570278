"""The paper's claims (Section V, Figs. 5-8), checked on the metrics of the five paper scenarios."""

from __future__ import annotations

from dataclasses import dataclass

PAPER_SCENARIOS = ("paper_craig", "paper_gas_compact", "paper_gas_neural", "paper_delta", "paper_non_pe")
LAST = "10.0-12.0"
TRAIN, NOVEL = "5.0-6.283", "6.283-12.0"


@dataclass
class Claim:
    text: str
    holds: bool | None  # None: a scenario it needs was not run
    evidence: str


def _i1(m: dict) -> dict:
    return m["parameters"]["I1"]


def check(metrics: dict[str, dict]) -> list[Claim]:
    """Each claim of the paper against the scenarios' metrics.json dicts (keyed by scenario name)."""
    claims: list[Claim] = []
    converging = ("paper_craig", "paper_gas_compact", "paper_gas_neural")
    for name in converging:
        m = metrics.get(name)
        s5 = _i1(m)["settle_5pct_s"] if m else None
        claims.append(Claim(f"Figs. 5-6: {name}: I1 within 5 % by 4 s and stays there",
                            None if m is None else (s5 is not None and s5 <= 4.0),
                            "not run" if m is None else f"5 % settling time {s5} s"))
    a, b = metrics.get("paper_gas_compact"), metrics.get("paper_gas_neural")
    if a and b:
        sa, sb = _i1(a)["settle_2pct_s"], _i1(b)["settle_2pct_s"]
        claims.append(Claim("Fig. 6: (44) reaches 2 % no later than (45)", sa is not None and (sb is None or sa <= sb),
                            f"2 % settling time (44) {sa} s, (45) {sb} s"))
    d = metrics.get("paper_delta")
    if d and all(n in metrics for n in converging):
        s2 = _i1(d)["settle_2pct_s"]
        others = {n: _i1(metrics[n])["max_abs_rel_error"].get(LAST) for n in converging}
        holds = (s2 is None or s2 > d["duration"] - 2.0) and all(v is not None and v <= 0.01 for v in others.values())
        claims.append(Claim("Fig. 7: delta's I1 not converged (leaves 2 % in the last 2 s; the others stay within 1 %)",
                            holds,
                            f"delta 2 % settling {s2} s, max abs I1 error in {LAST} s: "
                            + ", ".join(f"{n} {100 * v:.2f} %" for n, v in others.items())))
    f = metrics.get("paper_non_pe")
    if f:
        e5 = _i1(f)["rel_error"].get("5.0")
        rms = f["tracking_rms"]
        ratio = rms[NOVEL]["norm"] / rms[TRAIN]["norm"] if TRAIN in rms and NOVEL in rms else None
        claims.append(Claim("Fig. 8: I1 error at 5 s clearly nonzero (non-PE training)",
                            e5 is not None and abs(e5) > 0.05,
                            f"I1 error at 5 s {100 * e5:.1f} %" if e5 is not None else "no 5.0 s value"))
        claims.append(Claim("Fig. 8: RMS error on the novel trajectory >= 10x the training one, learning off",
                            ratio is not None and ratio >= 10,
                            f"RMS norm of E on {NOVEL} s / on {TRAIN} s = {ratio:.1f}" if ratio else "windows missing"))
    return claims


def table(claims: list[Claim]) -> str:
    mark = {True: "holds", False: "DOES NOT HOLD", None: "not run"}
    rows = ["| claim | result | evidence |", "|---|---|---|"]
    rows += [f"| {c.text} | {mark[c.holds]} | {c.evidence} |" for c in claims]
    return "\n".join(rows)
