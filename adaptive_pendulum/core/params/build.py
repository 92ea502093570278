"""From parameter values (the nodes' names, parameters.py) to the core's objects: the one mapping the nodes and the
offline loop share, so a parameter file means the same in both."""

from __future__ import annotations

from ...graph import TRAJECTORY_GENERATOR
from ..errors import BadInput
from ..laws import LearningLaw, law_class
from ..laws.robust import Robust
from .table import dependent_specs, segment_name
from ..model.pendulum import Pendulum
from ..model.conditions import Conditions
from ..model.plant import Plant
from ..model.trajectory import NAMED, Samples, Schedule, Segment, Sines

SINE_ARRAYS = ("amplitudes", "frequencies", "phases")


def sample_count(duration: float, dt: float) -> int:
    """Samples k = 0 .. N-1 with t_{N-1} = duration: 120001 for 12 s at 0.1 ms."""
    return int(round(duration / dt)) + 1


def pendulum_from(values: dict) -> Pendulum:
    """The pendulum (Table I) of a node's values; a controller does not know b and k (defaults stand in)."""
    return Pendulum(length=values["pendulum.length"], mass=values["pendulum.mass"],
                    inertia=tuple(values["pendulum.inertia"]), damping=values.get("pendulum.damping", 1.0),
                    stiffness=values.get("pendulum.stiffness", 1.0), gravity=values["pendulum.gravity"])


def schedule_from(values: dict) -> Schedule:
    """The trajectory of a node's values: trajectory.types, .starts, each segment's parameters, duration."""
    types, starts = tuple(values["trajectory.types"]), tuple(values["trajectory.starts"])
    Schedule.check(types, starts)
    segments = tuple(segment_from(kind, n, values) for n, kind in enumerate(types, 1))
    return Schedule(types, starts, segments, end=values.get("duration"))


def segment_from(kind: str, n: int, values: dict) -> Segment:
    """Segment n (from 1) of type `kind` from its parameters trajectory.segment<n>.* in `values`."""
    def get(key):
        name = segment_name(n, key)
        if values.get(name) is None:
            raise BadInput(f"{name} is not set (a {kind} segment needs it)")
        return values[name]

    if kind in NAMED:
        return NAMED[kind]
    if kind == "hold":
        return Sines.hold(get("angles"))
    if kind == "sines":
        joints = [[get(f"joint{i}.{a}") for a in SINE_ARRAYS] for i in (1, 2)]
        names = [[segment_name(n, f"joint{i}.{a}") for a in SINE_ARRAYS] for i in (1, 2)]
        return Sines.of(get("offsets"), joints, names)
    if kind == "samples":
        return Samples.read(get("file"), segment_name(n, "file"))
    raise BadInput(f"unknown trajectory type {kind!r}")


def trajectory_of(values: dict) -> list[dict]:
    """What a node's values say the trajectory is, without reading any file: per segment its type, start and
    own parameters (as metrics.json and `analyze` report it)."""
    prefix = {n: segment_name(n, "") for n in range(1, len(values.get("trajectory.types") or []) + 1)}
    own = {s.name: values.get(s.name) for s in dependent_specs(TRAJECTORY_GENERATOR, values)}
    return [{"type": kind, "start_s": float(start),
             "parameters": {k[len(prefix[n]):]: v for k, v in own.items() if k.startswith(prefix[n])}}
            for n, (kind, start) in enumerate(zip(values["trajectory.types"], values["trajectory.starts"]), 1)]


def plant_from(values: dict) -> Plant:
    return Plant(pendulum_from(values), values["dt"], values["integrator"], values["rk4_substeps"])


def conditions_from(values: dict) -> Conditions:
    """The plant's real conditions (core/model/conditions.py) of pendulum_plant's values (a bag of an older run has
    none: the ideal plant)."""
    d = Conditions()
    g = values.get
    return Conditions(angle_std=float(g("noise.angle_std", d.angle_std)),
                      velocity_std=float(g("noise.velocity_std", d.velocity_std)), seed=int(g("noise.seed", d.seed)),
                      acceleration=g("noise.acceleration", d.acceleration),
                      acceleration_cutoff=float(g("noise.acceleration_cutoff", d.acceleration_cutoff)),
                      torque_limit=tuple(g("saturation.torque", d.torque_limit)),
                      coulomb=tuple(g("friction.coulomb", d.coulomb)),
                      gravity_model=g("pendulum.gravity_model", d.gravity_model),
                      disturbance_amplitude=tuple(g("disturbance.amplitude", d.disturbance_amplitude)),
                      disturbance_frequency=tuple(g("disturbance.frequency", d.disturbance_frequency)),
                      substeps=int(g("rk4_substeps", d.substeps)))


def law_settings(values: dict, cls: type[LearningLaw]) -> dict:
    """What LearningLaw.configure takes, from feedforward_controller's values for the law `cls`."""
    return {"gains": values[f"{cls.name}.{cls.gain_name}"], "kp": values["kp"], "kd": values["kd"],
            "psi": values["psi"], "lump_inertia": values["lump_inertia"], "inertia_min": values["craig.inertia_min"],
            "robust": Robust.of(values)}


def law_from(values: dict, pendulum: Pendulum, name: str | None = None) -> LearningLaw:
    """The law a feedforward_controller with these values runs (`name` instead of its learning_law)."""
    cls = law_class(name or values["learning_law"])
    return cls(pendulum, values["dt"], initial_estimates=values["initial_estimates"], **law_settings(values, cls))
