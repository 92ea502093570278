"""Desired trajectories (47)/(48), Fig. 8's pair and the segment schedule (notes 16)."""

import math
import textwrap

import numpy as np
import pytest

from adaptive_pendulum.core.model.trajectory import Schedule, first_sample_at

TWO_PI = 2 * math.pi


def closed_form(name, t):
    """th_d, dth_d, ddth_d written out from the paper."""
    if name == "paper_pe":  # (47), (48)
        q = [2 * np.sin(4 * t) - np.sin(8 * t), 1 + np.cos(4 * t) - np.cos(8 * t)]
        dq = [8 * np.cos(4 * t) - 8 * np.cos(8 * t), -4 * np.sin(4 * t) + 8 * np.sin(8 * t)]
        ddq = [-32 * np.sin(4 * t) + 64 * np.sin(8 * t), -16 * np.cos(4 * t) + 64 * np.cos(8 * t)]
    else:  # Fig. 8: 1 - cos 2t, sin 2t
        q = [1 - np.cos(2 * t), np.sin(2 * t)]
        dq = [2 * np.sin(2 * t), 2 * np.cos(2 * t)]
        ddq = [4 * np.cos(2 * t), -4 * np.sin(2 * t)]
    return np.column_stack(q + dq + ddq)


@pytest.mark.parametrize("name", ["paper_pe", "non_pe"])
def test_segment_matches_the_paper(name):
    dt = 1e-3
    d = Schedule((name,), (0.0,)).samples(0, 3000, dt)
    assert np.allclose(d, closed_form(name, np.arange(3000) * dt), rtol=0, atol=1e-12)


@pytest.mark.parametrize("name", ["paper_pe", "non_pe"])
def test_derivatives_against_finite_differences(name):
    h = 1e-5
    d = Schedule((name,), (0.0,)).samples(0, 200001, h)  # 0 .. 2 s
    fd1 = (d[2:, 0:2] - d[:-2, 0:2]) / (2 * h)
    fd2 = (d[2:, 2:4] - d[:-2, 2:4]) / (2 * h)
    assert np.max(np.abs(fd1 - d[1:-1, 2:4])) < 1e-6
    assert np.max(np.abs(fd2 - d[1:-1, 4:6])) < 1e-5


def test_fig8_switch_in_a_schedule():
    dt = 1e-4
    sched = Schedule(("non_pe", "paper_pe"), (0.0, TWO_PI))
    k_switch = first_sample_at(TWO_PI, dt)
    assert k_switch == 62832 and (k_switch - 1) * dt < TWO_PI <= k_switch * dt
    k0 = k_switch - 2000
    d = sched.samples(k0, 4000, dt)
    t = (k0 + np.arange(4000)) * dt
    before, after = slice(0, 2000), slice(2000, 4000)
    assert np.allclose(d[before], closed_form("non_pe", t[before]), rtol=0, atol=1e-12)
    # each segment runs on the absolute clock: (47)/(48) have period pi/2, so this is their restart at 2 pi
    assert np.allclose(d[after], closed_form("paper_pe", t[after]), rtol=0, atol=1e-12)
    assert np.allclose(d[after], closed_form("paper_pe", t[after] - TWO_PI), rtol=0, atol=1e-9)
    # the switch is abrupt: th2d jumps from sin(4 pi) = 0 to 1 + cos 0 - cos 0 = 1
    assert d[2000, 1] - d[1999, 1] == pytest.approx(1.0, abs=1e-2)
    # derivatives stay consistent within each segment, on both sides of the switch
    for seg in (slice(0, 1999), slice(2000, 3999)):
        x = d[seg]
        fd = (x[2:, 0:4] - x[:-2, 0:4]) / (2 * dt)
        assert np.max(np.abs(fd - x[1:-1, 2:6])) < 2e-3


def test_samples_are_offset_invariant():
    sched = Schedule(("non_pe", "paper_pe"), (0.0, 1.0))
    whole = sched.samples(0, 2000, 1e-3)
    assert np.array_equal(sched.samples(900, 200, 1e-3), whole[900:1100])


def test_initial_state_is_desired_angles_zero_velocity():
    assert np.allclose(Schedule().initial_state(1e-4), [0.0, 1.0, 0.0, 0.0])
    assert np.allclose(Schedule(("non_pe",), (0.0,)).initial_state(1e-4), [0.0, 0.0, 0.0, 0.0])


@pytest.mark.parametrize("types,starts,word", [
    ((), (), "empty"), (("paper_pe",), (0.0, 1.0), "starts"), (("circle",), (0.0,), "circle"),
    (("paper_pe", "non_pe"), (0.5, 1.0), "0.0"), (("paper_pe", "non_pe"), (0.0, 0.0), "increasing"),
])
def test_bad_schedule_is_named(types, starts, word):
    with pytest.raises(ValueError, match=word):
        Schedule(types, starts)


# --- segments as data: sines, samples, hold (doc/scenarios.md) ------------------------------------------------------

def scenario_file(tmp_path, trajectory: str, extra: str = "", name: str = "s.yaml") -> str:
    """A scenario with this `trajectory:` block (indented by 6) on top of the defaults."""
    p = tmp_path / name
    p.write_text("/**:\n  ros__parameters:\n    dt: 0.001\n    duration: 12.0\n    trajectory:\n"
                 + textwrap.indent(textwrap.dedent(trajectory).strip("\n"), " " * 6) + "\n" + extra)
    return str(p)


def schedule_of(path: str, overrides=None) -> Schedule:
    from adaptive_pendulum.core.params import build as config
    from adaptive_pendulum.graph import TRAJECTORY_GENERATOR
    from adaptive_pendulum.core.params.scenario import Scenario

    return config.schedule_from(Scenario.load(path, overrides).node_values(TRAJECTORY_GENERATOR))


HALF_PI = "1.5707963267948966"
PAPER_PE_AS_SINES = f"""
    offsets: [0.0, 1.0]
    joint1:
      amplitudes: [2.0, -1.0]
      frequencies: [4.0, 8.0]
      phases: [0.0, 0.0]
    joint2:
      amplitudes: [1.0, -1.0]
      frequencies: [4.0, 8.0]
      phases: [{HALF_PI}, {HALF_PI}]
"""
NON_PE_AS_SINES = f"""
    offsets: [1.0, 0.0]
    joint1: {{amplitudes: [-1.0], frequencies: [2.0], phases: [{HALF_PI}]}}
    joint2: {{amplitudes: [1.0], frequencies: [2.0], phases: [0.0]}}
"""


def test_the_paper_trajectories_are_instances_of_sines(tmp_path):
    """(47)/(48) and Fig. 8's pair written as sines segments give the named types' samples, sample for sample, also
    in Fig. 8's schedule (switch at 2 pi on the absolute clock)."""
    seg = lambda n, body: f"segment{n}:\n" + textwrap.indent(textwrap.dedent(body).strip("\n"), "  ")  # noqa: E731
    for body, name in ((PAPER_PE_AS_SINES, "paper_pe"), (NON_PE_AS_SINES, "non_pe")):
        sched = schedule_of(scenario_file(tmp_path, "types: [sines]\nstarts: [0.0]\n" + seg(1, body)))
        named = Schedule((name,), (0.0,))
        for dt in (1e-3, 1e-4):
            assert np.array_equal(sched.samples(0, 12001, dt), named.samples(0, 12001, dt)), (name, dt)
        assert np.array_equal(sched.initial_state(1e-4), named.initial_state(1e-4))
    both = schedule_of(scenario_file(tmp_path, f"types: [sines, sines]\nstarts: [0.0, {TWO_PI!r}]\n"
                                     + seg(1, NON_PE_AS_SINES) + "\n" + seg(2, PAPER_PE_AS_SINES)))
    fig8 = Schedule(("non_pe", "paper_pe"), (0.0, TWO_PI))
    assert np.array_equal(both.samples(0, 120001, 1e-4), fig8.samples(0, 120001, 1e-4))
    assert [{k: v for k, v in j.items() if k not in ("from", "to")} for j in both.joins()] == [
        {k: v for k, v in j.items() if k not in ("from", "to")} for j in fig8.joins()]


def test_sines_derivatives_are_exact(tmp_path):
    sched = schedule_of(scenario_file(tmp_path, """
        types: [sines]
        starts: [0.0]
        segment1:
          offsets: [0.3, -0.2]
          joint1: {amplitudes: [1.4, -0.6, 0.1], frequencies: [3.0, 7.0, 0.0], phases: [0.0, 0.5, 1.0]}
          joint2: {amplitudes: [0.7], frequencies: [11.0], phases: [-2.0]}
    """))
    t = np.arange(5001) * 1e-3
    d = sched.samples(0, 5001, 1e-3)
    q1 = 0.3 + 1.4 * np.sin(3 * t) - 0.6 * np.sin(7 * t + 0.5) + 0.1 * np.sin(1.0)
    dq1 = 4.2 * np.cos(3 * t) - 4.2 * np.cos(7 * t + 0.5)
    ddq1 = -12.6 * np.sin(3 * t) + 29.4 * np.sin(7 * t + 0.5)
    q2 = -0.2 + 0.7 * np.sin(11 * t - 2.0)
    want = np.column_stack([q1, q2, dq1, 7.7 * np.cos(11 * t - 2.0), ddq1, -84.7 * np.sin(11 * t - 2.0)])
    assert np.max(np.abs(d - want)) < 1e-12


def smooth(t):
    """A smooth test trajectory and its exact derivatives."""
    q = np.column_stack([np.sin(2 * t) + 0.5 * np.cos(5 * t), 1 - np.cos(3 * t)])
    dq = np.column_stack([2 * np.cos(2 * t) - 2.5 * np.sin(5 * t), 3 * np.sin(3 * t)])
    ddq = np.column_stack([-4 * np.sin(2 * t) - 12.5 * np.cos(5 * t), 9 * np.cos(3 * t)])
    return q, dq, ddq


def write_csv(path, h: float, columns: int, t_end: float = 3.0, t0: float = 0.0):
    tt = t0 + np.arange(int(round((t_end - t0) / h)) + 1) * h
    header = ",".join(["t", "th1", "th2", "dth1", "dth2", "ddth1", "ddth2"][:1 + columns])
    np.savetxt(path, np.column_stack([tt, *smooth(tt)])[:, :1 + columns], delimiter=",", header=header,
               comments="")
    return path


def samples_errors(tmp_path, h: float, columns: int) -> list[float]:
    csv = write_csv(tmp_path / f"s{h}_{columns}.csv", h, columns)
    sched = schedule_of(scenario_file(tmp_path, f"types: [samples]\nstarts: [0.0]\nsegment1:\n  file: {csv}\n",
                                      name=f"s{h}_{columns}.yaml"), {"duration": 3.0})
    t = np.arange(3001) * 1e-3
    d = sched.samples(0, 3001, 1e-3)
    return [float(np.max(np.abs(d[:, 2 * m:2 * m + 2] - want))) for m, want in enumerate(smooth(t))]


# What the README states: a file of angles every 10 ms of this trajectory gives the angles within 1e-7 rad, the
# velocities within 1e-4 rad/s and the accelerations within 3e-2 rad/s^2 (worst at the ends), with the cubic
# spline's orders h^4, h^3, h^2; a file with the velocities (and accelerations) gives those much closer.
TOLERANCE = {2: (1e-7, 1e-4, 3e-2), 4: (1e-7, 1e-6, 1e-3), 6: (1e-7, 1e-6, 1e-5)}


@pytest.mark.parametrize("columns", [2, 4, 6])
def test_samples_spline_reproduces_a_smooth_trajectory(tmp_path, columns):
    coarse, fine = samples_errors(tmp_path, 0.01, columns), samples_errors(tmp_path, 0.005, columns)
    for err, tol in zip(coarse, TOLERANCE[columns]):
        assert err < tol, (coarse, TOLERANCE[columns])
    if columns == 2:  # the derivatives come from the spline: its convergence orders 4, 3, 2 when h halves
        assert all(c / f > m for c, f, m in zip(coarse, fine, (12.0, 6.0, 3.0))), (coarse, fine)


def test_samples_segment_after_sines_on_the_absolute_clock(tmp_path):
    csv = write_csv(tmp_path / "late.csv", 0.01, 2, t_end=4.0, t0=1.0)
    sched = schedule_of(scenario_file(tmp_path, f"""
        types: [paper_pe, samples, hold]
        starts: [0.0, 1.0, 3.0]
        segment2:
          file: {csv}
        segment3:
          angles: [0.25, -0.5]
    """), {"duration": 4.0})
    d = sched.samples(0, 4001, 1e-3)
    t = np.arange(4001) * 1e-3
    assert np.array_equal(d[:1000], Schedule().samples(0, 1000, 1e-3))
    q, dq, _ = smooth(t[1000:3000])
    assert np.max(np.abs(d[1000:3000, 0:2] - q)) < 1e-7 and np.max(np.abs(d[1000:3000, 2:4] - dq)) < 1e-4
    assert np.array_equal(d[3000:], np.tile([0.25, -0.5, 0.0, 0.0, 0.0, 0.0], (1001, 1)))  # hold
    # block by block (the generator) as at once (the offline loop)
    assert np.array_equal(np.vstack([sched.samples(k, 250, 1e-3) for k in range(0, 4000, 250)]), d[:4000])
    joins = sched.discontinuities()  # (47)/(48) -> the file at 1 s, the file -> the hold at 3 s
    assert len(joins) == 2 and "t = 1 s" in joins[0] and "t = 3 s" in joins[1], joins
    assert all("\n" not in j and "discontinuous" in j for j in joins)


def test_join_warnings_name_the_jump(tmp_path):
    """Fig. 8's switch jumps in th2 (0 -> 1) and dth2 (2 -> 0); a hold at the angles reached jumps in velocity only;
    a sines segment continuing the same function is continuous."""
    fig8 = Schedule(("non_pe", "paper_pe"), (0.0, TWO_PI)).discontinuities()
    assert len(fig8) == 1 and "angle by [0, +1] rad" in fig8[0] and "velocity by [0, -2] rad/s" in fig8[0], fig8
    held = schedule_of(scenario_file(tmp_path, f"""
        types: [non_pe, hold, sines]
        starts: [0.0, {TWO_PI!r}, 8.0]
        segment2:
          angles: [0.0, 0.0]
        segment3:
          offsets: [0.0, 0.0]
          joint1: {{amplitudes: [0.0], frequencies: [0.0], phases: [0.0]}}
          joint2: {{amplitudes: [0.0], frequencies: [0.0], phases: [0.0]}}
    """)).discontinuities()
    assert len(held) == 1 and "angle" not in held[0] and "velocity by [0, -2] rad/s" in held[0], held
    same = schedule_of(scenario_file(tmp_path, "types: [non_pe, sines]\nstarts: [0.0, 3.0]\nsegment2:\n"
                                     + textwrap.indent(textwrap.dedent(NON_PE_AS_SINES).strip("\n"), "  ")))
    assert same.discontinuities() == []
    assert same.joins()[0]["angle"] == [0.0, 0.0]
