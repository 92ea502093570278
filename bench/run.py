"""Benchmarks of adaptive_pendulum: middleware floor, lockstep graph, offline core, recorder, scaling.

    python bench/run.py                 # everything (about an hour on 2 cores)
    python bench/run.py --quick         # short durations, fewer repetitions (a few minutes)
    python bench/run.py --parts floor,graph --reps 3 --duration 12

Writes bench/results.json and prints a table. Every ROS run gets its own ROS_DOMAIN_ID from --domains
(default 160-169) and LOCALHOST discovery. Ratios are taken between figures measured in the same invocation.
"""

from __future__ import annotations

import argparse
import itertools
import json
import platform
import statistics
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import floor  # noqa: E402

PARTS = ("floor", "graph", "core", "recorder", "scaling")
FLOOR_ROLE = {"trajectory_generator": "trajectory", "pd_controller": "pd", "feedforward_controller": "feedforward",
              "pendulum_plant": "plant", "mcap_recorder": "logger", "composed": "all"}
GRAPH_SCENARIO = "paper_gas_compact"


def median(xs):
    xs = [x for x in xs if x is not None]
    return statistics.median(xs) if xs else None


class Bench:
    def __init__(self, args):
        self.a = args
        lo, hi = (int(v) for v in args.domains.split("-"))
        self.domains = itertools.cycle(range(lo, hi + 1))
        self.res: dict = {"machine": machine(), "started": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
                          "options": vars(args), "skipped": {}}

    def log(self, msg: str) -> None:
        print(f"[bench {time.strftime('%H:%M:%S')}] {msg}", file=sys.stderr, flush=True)

    # --- 1 ----------------------------------------------------------------------------------------------
    def floor_configs(self):
        """(layout, executor, spin): SingleThreadedExecutor with spin_once; EventsExecutor with spin_once and with
        spin_until_future_complete(never, timeout) (the executor's own loop, as the project's nodes spin)."""
        return [(layout, ex, spin) for layout in ("separate", "one")
                for ex, spin in (("single", "once"), ("events", "once"), ("events", "loop"))]

    def part_floor(self, configs=None, reps=None) -> dict:
        configs = configs or self.floor_configs()
        runs = {"/".join(c): [] for c in configs}
        for rep in range(reps or self.a.reps):
            for layout, ex, spin in configs:  # interleaved, so slow phases of the machine hit every config
                r = floor.measure(layout, ex, self.a.samples, next(self.domains), spin=spin)
                self.log(f"floor {layout}/{ex}/{spin} run {rep + 1}: {r['samples_per_s']:.0f} samples/s")
                runs[f"{layout}/{ex}/{spin}"].append(r)
        startup = {}  # CPU of start-up, discovery and shutdown alone: a 100-sample run per layout
        for layout in ("separate", "one"):
            startup[layout] = floor.measure(layout, "events", 100, next(self.domains), warmup=0, spin="loop")["cpu_s"]
        out = {}
        for key, rs in runs.items():
            cpu = {role: median([r["cpu_s"][role] for r in rs]) for role in rs[0]["cpu_s"]}
            n = rs[0]["samples"] + 1000
            base = startup[key.split("/")[0]]
            out[key] = {"samples_per_s": median([r["samples_per_s"] for r in rs]),
                        "runs": [r["samples_per_s"] for r in rs], "samples": rs[0]["samples"], "cpu_s": cpu,
                        "startup_cpu_s": base,
                        "cpu_us_per_sample": {role: (c - base[role]) / n * 1e6 for role, c in cpu.items()},
                        "peak_rss_mb": {role: max(r["peak_rss_mb"][role] for r in rs) for role in rs[0]["peak_rss_mb"]},
                        "logger_counts": rs[-1]["logger_counts"]}
        return out

    # --- 2 ----------------------------------------------------------------------------------------------
    def graph_configs(self):
        import graph

        recs = [False] + ([True] if graph.recorder_available() is None else [])
        return [(composed, rec) for composed in (False, True) for rec in recs]

    @staticmethod
    def graph_key(composed: bool, record: bool) -> str:
        return f"{'composed' if composed else 'separate'}/{'record' if record else 'no-record'}"

    def part_graph(self) -> dict | None:
        import graph

        why = graph.available()
        if why:
            self.res["skipped"]["graph"] = why
            self.log(f"graph skipped: {why}")
            return None
        if graph.recorder_available():
            self.res["skipped"]["graph_recorded"] = graph.recorder_available()
        runs = {self.graph_key(c, r): [] for c, r in self.graph_configs()}
        startup = {}
        for composed in (False, True):  # CPU of start-up and shutdown alone (a 100-sample run)
            s = graph.run_graph(GRAPH_SCENARIO, 0.01, False, composed, next(self.domains))
            startup["composed" if composed else "separate"] = {p: v["cpu_s"] for p, v in s["processes"].items()}
        trees = [None] + ([self.a.baseline] if self.a.baseline else [])
        if self.a.baseline:
            runs.update({"baseline:" + self.graph_key(c, r): [] for c, r in self.graph_configs()})
        for rep in range(self.a.reps):
            for composed, record in self.graph_configs():
                for tree in trees:  # this checkout and the baseline one in turn: figures measured side by side
                    s = graph.run_graph(GRAPH_SCENARIO, self.a.duration, record, composed, next(self.domains),
                                        tree=tree)
                    key = ("baseline:" if tree else "") + self.graph_key(composed, record)
                    self.log(f"graph {key} run {rep + 1}: {s['samples_per_s']:.0f} samples/s")
                    runs[key].append(s)
        out = {"scenario": GRAPH_SCENARIO, "duration_s": self.a.duration, "startup_cpu_s": startup, "configs": {}}
        for key, rs in runs.items():
            base = startup[key.split(":")[-1].split("/")[0]]
            n = rs[0]["samples"]
            procs = {p: {"cpu_s": median([r["processes"][p]["cpu_s"] for r in rs]),
                         "peak_rss_mb": max(r["processes"][p]["peak_rss_mb"] for r in rs)} for p in rs[0]["processes"]}
            for p, v in procs.items():
                v["cpu_us_per_sample"] = ((v["cpu_s"] - base.get(p, 0.0)) / n * 1e6 if p in base
                                          else v["cpu_s"] / n * 1e6)
            out["configs"][key] = {"samples_per_s": median([r["samples_per_s"] for r in rs]),
                                   "runs": [r["samples_per_s"] for r in rs], "samples": n,
                                   "real_time_factor": median([r["real_time_factor"] for r in rs]),
                                   "cpu_s_per_sim_s": median([r["cpu_s_per_sim_s"] for r in rs]), "processes": procs,
                                   "bag_mb": median([r.get("bag_mb") for r in rs]),
                                   "final_estimates": rs[-1].get("final_estimates")}
        if self.a.profile:
            self.log("graph: composed run under cProfile")
            out["profile_composed"] = graph.profile_composed(GRAPH_SCENARIO, min(self.a.duration, 1.0),
                                                             next(self.domains))
        return out

    @staticmethod
    def best_floor(fl: dict, layout: str) -> tuple[str, dict] | tuple[None, None]:
        """The faster EventsExecutor floor of a layout ('separate' or 'one'): the floor the graph is held to."""
        cands = [(k, v) for k, v in fl.items() if k.startswith(f"{layout}/events")]
        return max(cands, key=lambda kv: kv[1]["samples_per_s"]) if cands else (None, None)

    def graph_ratios(self) -> dict:
        fl, gr = self.res.get("floor"), self.res.get("graph")
        if not fl or not gr:
            return {}
        out = {}
        one_key, one = self.best_floor(fl, "one")
        for key, g in gr["configs"].items():
            layout = key.split(":")[-1].split("/")[0]
            same_key, same = self.best_floor(fl, "one" if layout == "composed" else "separate")
            out[key] = {
                "floor": same_key,
                "vs_floor_same_layout": g["samples_per_s"] / same["samples_per_s"] if same else None,
                # the paper's run: graph wall time for its samples over the one-process floor's time for as many
                "one_process_floor": one_key,
                "time_vs_one_process_floor": one["samples_per_s"] / g["samples_per_s"] if one else None,
                # marginal CPU per sample, graph process against the floor role that stands for it
                "cpu_us_per_sample": {p: {"graph": v["cpu_us_per_sample"],
                                          "floor": (same["cpu_us_per_sample"].get(FLOOR_ROLE.get(p, p))
                                                    if same else None)}
                                      for p, v in g["processes"].items()},
            }
            base = gr["configs"].get("baseline:" + key)
            if base:  # this checkout over the baseline checkout, interleaved runs of one invocation
                out[key]["vs_baseline"] = g["samples_per_s"] / base["samples_per_s"]
        return out

    # --- 3 ----------------------------------------------------------------------------------------------
    def part_core(self) -> dict:
        import core

        self.log("core: per-law runs, baselines, sweep")
        return core.measure(quick=self.a.quick)

    # --- 4 ----------------------------------------------------------------------------------------------
    def part_recorder(self) -> dict | None:
        import recorder

        why = recorder.available()
        if why:
            self.res["skipped"]["recorder"] = why
            self.log(f"recorder skipped: {why}")
            return None
        out = {"unpaced": [], "paced": None}
        for rep in range(self.a.reps):
            r = recorder.measure(self.a.recorder_samples, 0.0, next(self.domains))
            self.log(f"recorder unpaced run {rep + 1}: {r['messages_per_s']:.0f} msg/s, drops {r['drops'] or 'none'}")
            out["unpaced"].append(r)
        out["unpaced_messages_per_s"] = median([r["messages_per_s"] for r in out["unpaced"]])
        out["unpaced_zero_drops"] = all(r["zero_drops"] for r in out["unpaced"])
        # a long run paced at the graph's fastest measured rate, for drops and memory growth
        rates = [c["samples_per_s"] for c in (self.res.get("graph") or {}).get("configs", {}).values()]
        rate = max(rates) if rates else 3500.0
        r = recorder.measure(int(rate * self.a.recorder_seconds), rate, next(self.domains))
        self.log(f"recorder paced at {rate:.0f} samples/s for {self.a.recorder_seconds:.0f} s: "
                 f"drops {r['drops'] or 'none'}, RSS {r['rss_mb']['idle']:.0f} -> {r['rss_mb']['100%']:.0f} MB")
        out["paced"] = r
        return out

    # --- 5 ----------------------------------------------------------------------------------------------
    def part_scaling(self) -> dict | None:
        import graph

        why = graph.available()
        if why:
            self.res["skipped"]["scaling"] = why
            return None
        record = graph.recorder_available() is None
        out = {"recorded": record, "graph": {}}
        for layout in self.a.scaling_layouts.split(","):
            rows = []
            for d in (float(x) for x in self.a.scaling_durations.split(",")):
                if layout == "separate" and d > self.a.scaling_separate_max:
                    continue
                s = graph.run_graph(GRAPH_SCENARIO, d, record, layout == "composed", next(self.domains))
                peak = {p: v["peak_rss_mb"] for p, v in s["processes"].items()}
                self.log(f"scaling {layout} {d:g} s: {s['samples_per_s']:.0f} samples/s, "
                         f"peak RSS {max(peak.values()):.0f} MB")
                rows.append({"duration_s": d, "samples": s["samples"], "samples_per_s": s["samples_per_s"],
                             "cpu_s_per_sim_s": s["cpu_s_per_sim_s"], "peak_rss_mb": peak})
            out["graph"][layout] = rows
        core = (self.res.get("core") or {}).get("laws", {}).get("gas_compact", {}).get("scaling")
        out["core"] = core
        return out

    # --- all --------------------------------------------------------------------------------------------
    def run(self) -> dict:
        self.parts = self.a.parts.split(",")
        for part in PARTS:
            if part not in self.parts:
                continue
            if part == "core" and "core" in self.res:
                continue
            t0 = time.perf_counter()
            try:
                self.res[part] = getattr(self, f"part_{part}")()
            except Exception as exc:  # noqa: BLE001 - one failing part must not lose the others
                self.res.setdefault("errors", {})[part] = f"{type(exc).__name__}: {exc}"
                self.log(f"{part} failed: {exc}")
            self.res.setdefault("part_seconds", {})[part] = time.perf_counter() - t0
            if part == "graph":
                self.res["graph_ratios"] = self.graph_ratios()
            self.save()
        self.res["finished"] = time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())
        self.save()
        return self.res

    def save(self) -> None:
        Path(self.a.out).write_text(json.dumps(self.res, indent=2))


def machine() -> dict:
    import os

    import numpy
    try:
        import numba
        nb = numba.__version__
    except ImportError:
        nb = None
    cpu = (next((line.split(":", 1)[1].strip() for line in Path("/proc/cpuinfo").read_text().splitlines()
                 if line.startswith("model name")), platform.processor())
           if Path("/proc/cpuinfo").exists() else platform.processor())
    return {"cpu": cpu, "cores": os.cpu_count(), "python": platform.python_version(), "numpy": numpy.__version__,
            "numba": nb, "os": platform.platform(), "load_avg_at_start": os.getloadavg()}


def table(res: dict) -> str:
    rows = [("part", "configuration", "figure", "ratio")]
    fl = res.get("floor") or {}
    for key, v in fl.items():
        rows.append(("floor", key, f"{v['samples_per_s']:.0f} samples/s", ""))
    gr = res.get("graph") or {}
    ratios = res.get("graph_ratios") or {}
    for key, v in gr.get("configs", {}).items():
        r = ratios.get(key, {})
        rt = r.get("vs_floor_same_layout")
        tt = r.get("time_vs_one_process_floor")
        rss = max(p["peak_rss_mb"] for p in v["processes"].values())
        rows.append(("graph", key, f"{v['samples_per_s']:.0f} samples/s, RTF {v['real_time_factor']:.3f}, "
                     f"{v['cpu_s_per_sim_s']:.1f} CPU s/sim s, peak RSS {rss:.0f} MB",
                     (f"{rt:.2f}x floor" if rt else "") + (f"; time {tt:.2f}x 1-proc floor" if tt else "")
                     + (f"; {r['vs_baseline']:.2f}x baseline" if r.get("vs_baseline") else "")))
    co = res.get("core") or {}
    base = (co.get("baseline") or {})
    nl = (base.get("numpy_loop") or {}).get("run_s")
    iv = (base.get("solve_ivp_rk45") or {}).get("run_s")
    if co.get("compile_cold_cache"):
        rows.append(("core", "compile (empty numba cache)",
                     f"{co['compile_cold_cache']['first_run_s']:.2f} s first run()", ""))
    for law, v in co.get("laws", {}).items():
        ratio = f"{nl / v['warm_run_s']:.0f}x faster than NumPy loop" if nl else ""
        if iv and law == "gas_compact":
            ratio += f", {iv / v['warm_run_s']:.0f}x than solve_ivp"
        rows.append(("core", f"{law} 12 s @ 0.1 ms", f"warm {v['warm_run_s'] * 1e3:.1f} ms "
                     f"({v['samples_per_s'] / 1e6:.1f} M samples/s), first call {v['first_run_s']:.2f} s", ratio))
    if nl:
        rows.append(("core", "baseline NumPy loop (gas_compact)", f"{nl:.2f} s, estimates differ by "
                     f"{base['numpy_loop']['max_abs_diff_estimates']:.1e}", ""))
    if iv:
        rows.append(("core", "baseline solve_ivp RK45 (continuous)", f"{iv:.2f} s, estimates differ by "
                     f"{base['solve_ivp_rk45']['max_abs_diff_estimates']:.1e} (no ZOH)", ""))
    sw = co.get("sweep")
    if sw:
        rows.append(("core", f"sweep of {sw['runs']} gas_compact runs", f"{sw['sweep_runs_per_s']:.1f} runs/s "
                     f"(one by one {sw['one_by_one_runs_per_s']:.1f})", f"{sw['speedup']:.2f}x"))
    rec = res.get("recorder") or {}
    if rec:
        rows.append(("recorder", "unpaced",
                     f"{rec['unpaced_messages_per_s']:.0f} msg/s, zero drops: {rec['unpaced_zero_drops']}", ""))
        p = rec.get("paced")
        if p:
            rows.append(("recorder", f"paced {p['rate_samples_per_s']:.0f} samples/s "
                         f"(got {p['samples_per_s']:.0f}), {p['seconds']:.0f} s",
                         f"{p['messages_per_s']:.0f} msg/s, drops {p['drops'] or 'none'}, "
                         f"RSS idle {p['rss_mb']['idle']:.0f}, "
                         f"25% {p['rss_mb']['25%']:.0f}, end {p['rss_mb']['100%']:.0f} MB, "
                         f"{p['rss_mb']['growth_mb_per_min_second_half']:+.1f} MB/min", ""))
    sc = res.get("scaling") or {}
    for layout, rs in (sc.get("graph") or {}).items():
        rows.append(("scaling", f"graph {layout}",
                     ", ".join(f"{r['duration_s']:g} s: {r['samples_per_s']:.0f}" for r in rs) + " samples/s", ""))
    if sc.get("core"):
        rows.append(("scaling", "core gas_compact",
                     ", ".join(f"{r['duration_s']:g} s: {r['samples_per_s'] / 1e6:.1f}M"
                               + (f" (best {r['samples_per_s_best'] / 1e6:.1f}M)" if "samples_per_s_best" in r else "")
                               for r in sc["core"]) + " samples/s", ""))
    for k, v in (res.get("skipped") or {}).items():
        rows.append(("skipped", k, v, ""))
    for k, v in (res.get("errors") or {}).items():
        rows.append(("ERROR", k, v[:200], ""))
    w = [max(len(r[i]) for r in rows) for i in range(4)]
    return "\n".join("  ".join(c.ljust(w[i]) for i, c in enumerate(r)).rstrip() for r in rows)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--parts", default=",".join(PARTS), help=f"comma-separated subset of {','.join(PARTS)}")
    p.add_argument("--quick", action="store_true", help="short runs: 5k floor samples, 2 s graph runs, 1 repetition")
    p.add_argument("--reps", type=int, help="repetitions per configuration (median reported; default 3, quick 1)")
    p.add_argument("--samples", type=int, help="floor samples per run (default 20000, quick 5000)")
    p.add_argument("--duration", type=float, help="simulated seconds per graph run (default 12, quick 2)")
    p.add_argument("--recorder-samples", type=int, help="samples per unpaced recorder run (default 50000, quick 10000)")
    p.add_argument("--recorder-seconds", type=float,
                   help="wall seconds of the paced recorder run (default 120, quick 15)")
    p.add_argument("--scaling-durations", default=None, help="simulated seconds (default 1,4,12,48; quick 1,4)")
    p.add_argument("--scaling-layouts", default="composed,separate")
    p.add_argument("--scaling-separate-max", type=float, default=12.0,
                   help="longest separate-process scaling run in simulated s (default 12: 48 s takes ~12 min)")
    p.add_argument("--no-profile", dest="profile", action="store_false",
                   help="skip the cProfile run of the composed graph")
    p.add_argument("--domains", default="160-169", help="ROS_DOMAIN_ID range to use, one id per run")
    p.add_argument("--baseline", metavar="DIR",
                   help="another checkout (e.g. a git worktree of an older commit): every graph run also runs from it, "
                        "interleaved, and the table gives this checkout's rate over the baseline's")
    p.add_argument("--out", default=str(HERE / "results.json"))
    a = p.parse_args(argv)
    q = a.quick
    a.reps = a.reps or (1 if q else 3)
    a.samples = a.samples or (5000 if q else 20000)
    a.duration = a.duration or (2.0 if q else 12.0)
    a.recorder_samples = a.recorder_samples or (10000 if q else 50000)
    a.recorder_seconds = a.recorder_seconds or (15.0 if q else 120.0)
    a.scaling_durations = a.scaling_durations or ("1,4" if q else "1,4,12,48")
    bad = [x for x in a.parts.split(",") if x not in PARTS]
    if bad:
        p.error(f"unknown part(s) {', '.join(bad)} (choose from {', '.join(PARTS)})")
    res = Bench(a).run()
    print(table(res))
    print(f"wrote {a.out}")
    return 1 if res.get("errors") else 0


if __name__ == "__main__":
    sys.exit(main())
