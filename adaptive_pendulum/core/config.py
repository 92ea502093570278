"""From parameter values (the nodes' names, parameters.py) to the core's objects: the one mapping the nodes and the
offline loop share, so a parameter file means the same in both."""

from __future__ import annotations

from .laws import LearningLaw, law_class
from .pendulum import Pendulum
from .plant import Plant
from .trajectory import Schedule


def sample_count(duration: float, dt: float) -> int:
    """Samples k = 0 .. N-1 with t_{N-1} = duration: 120001 for 12 s at 0.1 ms."""
    return int(round(duration / dt)) + 1


def pendulum_from(values: dict) -> Pendulum:
    """The pendulum (Table I) of a node's values; a controller does not know b and k (defaults stand in)."""
    return Pendulum(length=values["pendulum.length"], mass=values["pendulum.mass"],
                    inertia=tuple(values["pendulum.inertia"]), damping=values.get("pendulum.damping", 1.0),
                    stiffness=values.get("pendulum.stiffness", 1.0), gravity=values["pendulum.gravity"])


def schedule_from(values: dict) -> Schedule:
    return Schedule(tuple(values["trajectory.types"]), tuple(values["trajectory.starts"]))


def plant_from(values: dict) -> Plant:
    return Plant(pendulum_from(values), values["dt"], values["integrator"], values["rk4_substeps"])


def law_settings(values: dict, cls: type[LearningLaw]) -> dict:
    """What LearningLaw.configure takes, from feedforward_controller's values for the law `cls`."""
    return {"gains": values[f"{cls.name}.{cls.gain_name}"], "kp": values["kp"], "kd": values["kd"],
            "psi": values["psi"], "lump_inertia": values["lump_inertia"], "inertia_min": values["craig.inertia_min"]}


def law_from(values: dict, pendulum: Pendulum, name: str | None = None) -> LearningLaw:
    """The law a feedforward_controller with these values runs (`name` instead of its learning_law)."""
    cls = law_class(name or values["learning_law"])
    return cls(pendulum, values["dt"], initial_estimates=values["initial_estimates"], **law_settings(values, cls))
