"""Every ROS parameter of the graph, once: name, default, meaning, range, owning nodes, live or read-only.

The nodes declare their parameters from this table (with ParameterDescriptor) and validate sets with
`check`; the offline loop reads scenario files through the same table, so both see the same names, defaults
and errors.

A trajectory segment's own parameters are templates: `trajectory.segment<n>.offsets` is declared as
`trajectory.segment2.offsets` when the second entry of trajectory.types is `sines` (segments count from 1;
`<i>` is the joint, 1 or 2). `dependent_specs` resolves them for a node's values, `spec_of` finds the Spec of
any name.
"""

from __future__ import annotations

import array
import math
import re
from dataclasses import dataclass, replace

# short names for the owner column of the table below (graph.py names the nodes; nothing imports these from here)
from ...graph import BAG_PLAYER as PLAYER
from ...graph import FEEDFORWARD_CONTROLLER as FF
from ...graph import LIVE_VIEW as LIVE
from ...graph import MCAP_RECORDER as RECORDER
from ...graph import PD_CONTROLLER as PD
from ...graph import PENDULUM_PLANT as PLANT
from ...graph import TRAJECTORY_GENERATOR as TRAJ
from ..model.conditions import ACCELERATION_SOURCES, GRAVITY_MODELS
from ..model.plant import INTEGRATORS
from ..model.trajectory import TYPES

__all__ = ["BY_NAME", "LAW_NAMES", "MODIFICATIONS", "SPECS", "Spec", "defaults", "specs_for", "spec_of",
           "dependent_specs", "segment_name"]

SEGMENT_PREFIX = "trajectory.segment"


@dataclass(frozen=True)
class Spec:
    name: str
    default: object  # None: no default, the parameter must be set wherever it applies (`required`)
    description: str
    nodes: tuple[str, ...]
    low: float | None = None  # inclusive lower bound for numbers and every array element
    high: float | None = None
    low_open: bool = False  # True: the lower bound itself is not allowed
    choices: tuple[str, ...] | None = None
    length: int | None = None  # fixed array length
    read_only: bool = False
    element: type | None = None  # the value's (element) type where there is no default
    array: bool = False  # an array, where there is no default
    segment_types: tuple[str, ...] = ()  # a template: a parameter of each trajectory segment of these types

    @property
    def required(self) -> bool:
        return self.default is None

    @property
    def is_array(self) -> bool:
        return self.array if self.required else isinstance(self.default, list)

    @property
    def kind(self) -> type:
        if self.required:
            return self.element
        v = self.default[0] if isinstance(self.default, list) else self.default
        return type(v)

    @property
    def template(self) -> bool:
        return "<n>" in self.name

    def resolve(self, n: int, i: int | None = None) -> "Spec":
        """This template for segment n (from 1) and joint i."""
        return replace(self, name=self.name.replace("<n>", str(n)).replace("<i>", str(i)))

    def check(self, value) -> str | None:
        """None if `value` (coerced) is acceptable, else a one-line reason naming the parameter and the bound."""
        if value is None and self.required:
            return f"{self.name} is not set (a {' or '.join(self.segment_types)} segment needs it)"
        is_list = self.is_array
        if is_list != isinstance(value, (list, tuple)):
            return f"{self.name} must be {'an array' if is_list else 'a single value'}, got {value!r}"
        items = list(value) if is_list else [value]
        if self.length is not None and len(items) != self.length:
            return f"{self.name} needs {self.length} values, got {len(items)}"
        if is_list and not items:
            return f"{self.name} must not be empty"
        for v in items:
            reason = self._check_item(v)
            if reason:
                return reason
        return None

    def _check_item(self, v) -> str | None:
        kind = self.kind
        if kind is bool:
            if not isinstance(v, bool):
                return f"{self.name} must be true or false, got {v!r}"
            return None
        if kind is str:
            if not isinstance(v, str):
                return f"{self.name} must be a string, got {v!r}"
            if self.choices and v not in self.choices:
                return f"{self.name} {v!r} is not one of {', '.join(self.choices)}"
            return None
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            return f"{self.name} must be a number, got {v!r}"
        if kind is int and not isinstance(v, int):
            return f"{self.name} must be an integer, got {v!r}"
        if not math.isfinite(v):
            return f"{self.name} must be finite, got {v!r}"
        if self.low is not None and (v < self.low or (self.low_open and v == self.low)):
            op = ">" if self.low_open else ">="
            return f"{self.name} must be {op} {self.low:g}, got {v!r}"
        if self.high is not None and v > self.high:
            return f"{self.name} must be <= {self.high:g}, got {v!r}"
        return None

    def coerce(self, value):
        """Values as ROS tools send them, in the declared type: the parameter service hands arrays over as
        array.array, YAML and the command line give ints for doubles."""
        if isinstance(value, array.array):
            value = value.tolist()
        if value is None:
            return None
        if self.kind is float:
            if isinstance(value, (list, tuple)):
                return [float(v) if isinstance(v, int) and not isinstance(v, bool) else v for v in value]
            if isinstance(value, int) and not isinstance(value, bool):
                return float(value)
        if isinstance(value, tuple):
            return list(value)
        return value


_ALL_LAW = (TRAJ, PLANT, PD, FF)
#: The four laws of Section V (core/laws/: one class each, `name` one of these; test_core_parameters guards it).
LAW_NAMES = ("craig", "gas_compact", "gas_neural", "delta")
#: The robust modifications of core/laws/robust.py (issue 24), "none" the paper's pure laws.
MODIFICATIONS = ("none", "sigma", "e_mod", "projection", "dead_zone")
SPECS: tuple[Spec, ...] = (
    Spec("dt", 1e-4, "Control period in s (Table II: 0.1 ms; doc/paper-notes.md#17)", _ALL_LAW, 1e-6, 0.1,
         read_only=True),
    Spec("duration", 12.0, "Length of the run in simulated s", (TRAJ, PLANT), 0.0, 1e6, low_open=True, read_only=True),
    Spec("trajectory.types", ["paper_pe"],
         "Trajectory type of each segment: paper_pe = (47)/(48), non_pe = Fig. 8's training pair, sines, samples, "
         "hold (their parameters: `trajectory.segment<n>.*`; doc/scenarios.md)", (TRAJ, PLANT), choices=TYPES,
         read_only=True),
    Spec("trajectory.starts", [0.0], "Start time in s of each segment (first 0.0, increasing)", (TRAJ, PLANT), 0.0,
         read_only=True),
    Spec(f"{SEGMENT_PREFIX}<n>.offsets", [0.0, 0.0],
         "sines segment: the constant part c_i of th_id of each joint, rad", (TRAJ, PLANT), length=2, read_only=True,
         segment_types=("sines",)),
    Spec(f"{SEGMENT_PREFIX}<n>.joint<i>.amplitudes", None,
         "sines segment: amplitude a in rad of each sinusoid a sin(w t + phi) of the joint", (TRAJ, PLANT),
         read_only=True, element=float, array=True, segment_types=("sines",)),
    Spec(f"{SEGMENT_PREFIX}<n>.joint<i>.frequencies", None,
         "sines segment: angular frequency w in rad/s of each sinusoid of the joint", (TRAJ, PLANT), 0.0,
         read_only=True, element=float, array=True, segment_types=("sines",)),
    Spec(f"{SEGMENT_PREFIX}<n>.joint<i>.phases", None,
         "sines segment: phase phi in rad of each sinusoid of the joint", (TRAJ, PLANT), read_only=True,
         element=float, array=True, segment_types=("sines",)),
    Spec(f"{SEGMENT_PREFIX}<n>.angles", None,
         "hold segment: the constant th_1d, th_2d in rad (zero velocity and acceleration)", (TRAJ, PLANT), length=2,
         read_only=True, element=float, array=True, segment_types=("hold",)),
    Spec(f"{SEGMENT_PREFIX}<n>.file", None,
         "samples segment: CSV file of t, th1, th2 [, dth1, dth2 [, ddth1, ddth2]] (s on the run's clock, rad, rad/s, "
         "rad/s^2; a relative path is from the working directory), cubic-spline interpolated", (TRAJ, PLANT),
         read_only=True, element=str, segment_types=("samples",)),
    Spec("pendulum.length", 1.0, "L in m (Table I), known to the controllers", (PLANT, FF), 0.0, 100.0, low_open=True,
         read_only=True),
    Spec("pendulum.mass", 1.0, "m in kg (Table I), known to the controllers", (PLANT, FF), 0.0, 1e4, low_open=True,
         read_only=True),
    Spec("pendulum.inertia", [1.33, 1.33], "True I1, I2 in kg m^2 (Table I); the GAS laws' M^-1 (doc/paper-notes.md#9)",
         (PLANT, FF), 0.0, 1e4, low_open=True, length=2, read_only=True),
    Spec("pendulum.damping", 1.0, "True coupling damping b (Table I); the feedforward controller reads it only for "
         "the Lyapunov diagnostic", (PLANT, FF), 0.0, 1e4, read_only=True),
    Spec("pendulum.stiffness", 1.0, "True coupling stiffness k (Table I); the feedforward controller reads it only "
         "for the Lyapunov diagnostic", (PLANT, FF), 0.0, 1e4, read_only=True),
    Spec("pendulum.gravity", 9.81, "g in m/s^2 (doc/paper-notes.md#7), known to the controllers", (PLANT, FF), 0.0,
         100.0, read_only=True),
    Spec("integrator", "exact", "Per-sample integration of the held input: exact (matrix exponential) or rk4 substeps "
         "(with gravity_model sine, friction or a disturbance the plant is not linear and always uses rk4)",
         (PLANT,), choices=INTEGRATORS, read_only=True),
    Spec("rk4_substeps", 10, "RK4 substeps per control period (integrator rk4, and the nonlinear plant)", (PLANT,), 1,
         100000, read_only=True),
    Spec("pendulum.gravity_model", "linear", "Gravity of the plant: linear = mgL theta as in (29) (the paper's), sine "
         "= mgL sin(theta), the nonlinear pendulum (integrated by RK4, rk4_substeps; the controllers keep the linear "
         "model; doc/robustness.md)", (PLANT,), choices=GRAVITY_MODELS, read_only=True),
    Spec("noise.angle_std", 0.0, "Sensor noise: standard deviation in rad of the Gaussian noise on the published "
         "angles (0: none; doc/robustness.md)", (PLANT,), 0.0, 10.0, read_only=True),
    Spec("noise.velocity_std", 0.0, "Sensor noise: standard deviation in rad/s of the Gaussian noise on the published "
         "velocities (0: none)", (PLANT,), 0.0, 100.0, read_only=True),
    Spec("noise.seed", 0, "Seed of the sensor noise (counter-based: sample k's noise depends only on the seed and k, "
         "so simulate, run and run --composed draw the same)", (PLANT,), 0, 2**62, read_only=True),
    Spec("noise.acceleration", "auto", "The acceleration published for Craig's W (42): true = (27) at the start of the "
         "held sample (doc/paper-notes.md#11), filtered = the low-passed difference of the measured velocity (what a "
         "robot has), auto = filtered when there is sensor noise, else true", (PLANT,),
         choices=ACCELERATION_SOURCES, read_only=True),
    Spec("noise.acceleration_cutoff", 50.0, "Cutoff in Hz of the first-order low-pass on the velocity difference "
         "(noise.acceleration filtered)", (PLANT,), 0.0, 1e6, low_open=True, read_only=True),
    Spec("saturation.torque", [0.0, 0.0], "Torque limit per joint in N m: the applied torque is clipped to "
         "+-limit (0: no limit)", (PLANT,), 0.0, 1e9, length=2, read_only=True),
    Spec("friction.coulomb", [0.0, 0.0], "Coulomb friction torque per pivot in N m, F_c sign(dtheta_i) against the "
         "motion (0: none; integrated by RK4)", (PLANT,), 0.0, 1e6, length=2, read_only=True),
    Spec("disturbance.amplitude", [0.0, 0.0], "External disturbance torque a_i sin(w_i t) per joint: amplitude a_i in "
         "N m (0: none; integrated by RK4)", (PLANT,), 0.0, 1e6, length=2, read_only=True),
    Spec("disturbance.frequency", [1.0, 1.0], "External disturbance torque: angular frequency w_i in rad/s per joint",
         (PLANT,), 0.0, 1e6, length=2, read_only=True),
    Spec("state_bound", 1e3, "Stop the run when |angle| or |velocity| exceeds this (divergence)", (PLANT,), 0.0, 1e12,
         low_open=True),
    Spec("step_timeout", 10.0, "Wall seconds the plant waits for a sample's contributions (it warns every second "
         "before; a link cut of a few seconds pauses the run)", (PLANT,), 0.0, 3600.0, low_open=True),
    Spec("sync", "lockstep", "lockstep: each sample waits for every contribution (the offline numbers exactly); "
         "realtime: ticks every dt of wall time on absolute deadlines, applies the newest contributions (zero-order "
         "hold), counts late ones, never waits (the controllers read it for realtime_priority)", (PLANT, PD, FF),
         choices=("lockstep", "realtime"), read_only=True),
    Spec("on_timeout", "stop", "On a missing contribution: stop the run, or hold the last torque and count the miss",
         (PLANT,), choices=("stop", "hold")),
    Spec("contribution_publishers", [PD, FF], "The one node allowed to publish each contribution (pd/effort, "
         "feedforward/effort, in this order; relative: in the plant's namespace): the plant accepts a message only "
         "from that node's writer seen at start, by publisher GID (#12)", (PLANT,), length=2, read_only=True),
    Spec("unexpected_publishers", "stop", "Another publisher on a contribution topic (another node, or a second "
         "instance of the expected one): stop the run naming it, or ignore its messages and count them; either way "
         "no message of it enters the sum", (PLANT,), choices=("stop", "ignore")),
    Spec("on_overload", "stop", "sync realtime: when more than overload_fraction of one second's contributions came "
         "late or not at all, stop the run as failed (a result under overload is not a result) or warn once and go "
         "on; either way metrics.json and analyze record it", (PLANT,), choices=("stop", "warn")),
    Spec("overload_fraction", 0.2, "sync realtime: the fraction of late or missed contributions over one second "
         "that counts as overload", (PLANT,), 0.0, 1.0, low_open=True),
    Spec("realtime_priority", 50, "sync realtime: the SCHED_FIFO priority of this process's threads (as "
         "ros2_control's controller manager runs its loop); 0 = normal scheduling; where the OS refuses, one "
         "warning line and normal scheduling", (PLANT, PD, FF), 0, 99, read_only=True),
    Spec("cpu_affinity", [-1], "sync realtime: the CPU numbers this process may run on ([-1]: any)", (PLANT, PD, FF),
         -1, 4095, read_only=True),
    Spec("lock_memory", True, "sync realtime: lock this process's memory (mlockall) where permitted, so that no page "
         "fault delays a tick", (PLANT, PD, FF), read_only=True),
    Spec("end_with_run", True, "When the run is over, end (the process exits): the plant once its readers have "
         "every sample, the recorder once its bag is closed, the generator and the controllers when their plant "
         "reports the end; so a graph started by hand or by the launch file leaves nothing running. False: stay "
         "for the next experiment (a managed graph, #25)", (TRAJ, PLANT, PD, FF, RECORDER), read_only=True),
    Spec("autostart", True, "Configure and activate by itself at start (a managed node, #25; false: wait for a "
         "lifecycle manager, `adaptive-pendulum run` or the launch file, or `ros2 lifecycle set`)",
         (TRAJ, PLANT, PD, FF, RECORDER, PLAYER, LIVE), read_only=True),
    Spec("run_id", "", "The experiment this node belongs to (`adaptive-pendulum run` sets it): every report carries "
         "it, and the bring-up and the recorder take reports of their own run only", (TRAJ, PLANT, PD, FF, RECORDER),
         read_only=True),
    Spec("kp", [25.0, 25.0],
         "Proportional gains Kp of (8) (doc/paper-notes.md#8: omega_n = 5 rad/s); Craig's servo gains in (2)",
         (PD, FF), 0.0, 1e9, length=2),
    Spec("kd", [10.0, 10.0], "Derivative gains Kd of (8) (critically damped); Craig's servo gains in (2)", (PD, FF),
         0.0, 1e9, length=2),
    Spec("psi", [1.0, 1.0], "Filtered-error gains Psi of (6)/(43) (Table II)", (FF,), 0.0, 1e9, length=2),
    Spec("learning_law", "gas_compact", "craig (41), gas_compact (44), gas_neural (45), delta (46)", (FF,),
         choices=LAW_NAMES),
    Spec("learning_enabled", True, "Adapt the estimates (false: frozen, the feedforward still acts)", (FF,)),
    Spec("learning_stop_time", -1.0, "Freeze learning from this simulated time on, in s (negative: never; Fig. 8: 5 s)",
         (FF,)),
    Spec("initial_estimates", [1.0, 1.0, 0.8, 0.8],
         "Initial Pi-hat = [I1, I2, b, k] (doc/paper-notes.md#7); mapped by (37) for the 8-weight laws",
         (FF,), length=4, read_only=True),
    Spec("ff_lead", 0.0, "Form the feedforward torque from the desired signals this many control periods ahead; 0.5 "
         "compensates the zero-order hold's half-period delay (doc/paper-notes.md#17). 0: the paper's", (FF,), 0.0,
         2.0),
    Spec("lump_inertia", False,
         "GAS laws: lump M^-1 into Gamma (paper) instead of using the true inertia (doc/paper-notes.md#9)", (FF,)),
    Spec("craig.gamma", [1.0, 1.0, 2.0, 15.0], "Gamma = diag of (41) for [I1, I2, b, k] (Table II)", (FF,), 0.0, 1e9,
         length=4),
    Spec("craig.inertia_min", 0.05, "Lower bound on Craig's I-hat, keeps M-hat invertible (doc/paper-notes.md#11)",
         (FF,), 0.0, 1e4, low_open=True),
    Spec("gas_compact.gamma", [2.0, 2.0, 4.0, 20.0], "Gamma = diag of (44) for [I1, I2, b, k] (Table II)", (FF,), 0.0,
         1e9, length=4),
    Spec("gas_neural.gamma", [1.0, 5.0, 100.0, 50.0, 1.0, 5.0, 50.0, 100.0],
         "Gamma_1, Gamma_2 of (45) for [w11..w41, w12..w42] (Table II, doc/paper-notes.md#10)", (FF,), 0.0, 1e9,
         length=8),
    Spec("delta.eta", [0.1] * 8,
         "Per-sample learning rates eta of (46) for [w11..w41, w12..w42] (Table II; Fig. 8 per input)",
         (FF,), 0.0, 1e9, length=8),
)
# The robust modifications of every law (core/laws/robust.py; doc/robustness.md), live like the gains.
SPECS += (
    Spec("robust.modification", "none", "Robust modification of the adaptation law: none (the paper's), sigma "
         "(leakage), e_mod (Narendra-Annaswamy), projection (onto robust.lower..upper), dead_zone (Peterson-Narendra) "
         "(doc/robustness.md)", (FF,), choices=MODIFICATIONS),
    Spec("robust.sigma", 0.05, "sigma-modification: leakage rate sigma in 1/s of d(est)/dt = Gamma W^T s - sigma "
         "(est - est0), est0 the initial estimates", (FF,), 0.0, 1e9),
    Spec("robust.nu", 2.0, "e-modification: gain nu in 1/rad of the leakage nu |E_f| (est - est0)", (FF,), 0.0,
         1e9),
    Spec("robust.lower", [0.05, 0.05, 0.0, 0.0], "projection: lower bounds on [I1, I2, b, k] (mapped to the weights "
         "by (37))", (FF,), 0.0, 1e9, length=4),
    Spec("robust.upper", [10.0, 10.0, 10.0, 10.0], "projection: upper bounds on [I1, I2, b, k] (mapped to the weights "
         "by (37))", (FF,), 0.0, 1e9, length=4),
    Spec("robust.dead_zone", 0.02, "dead zone: width d0 in rad/s of |E_f| (43) below which the law does not adapt "
         "(the continuous dead zone: the training signal scaled by max(0, 1 - d0/|E_f|))", (FF,), 0.0, 1e9),
)
# The monitors (observe only: no effect on the numbers of a run).
SPECS += (
    Spec("excitation.rho", 2.0, "Window rho in s of the persistent-excitation matrix (50) of the law's regressor "
         "(rounded to whole publish periods)", (FF,), 0.0, 1e4, low_open=True),
    Spec("excitation.rate", 10.0, "Rate in Hz (simulated time) of feedforward/excitation: smallest eigenvalue and "
         "least-excited direction of (50) (0: not published; the metrics then use 10 Hz)", (FF,), 0.0, 1e6),
    Spec("lyapunov.rate", 100.0, "Rate in Hz (simulated time) of feedforward/lyapunov: V of (20) for the GAS laws, "
         "a simulation diagnostic with the true parameters (0: not published)", (FF,), 0.0, 1e6),
)
# Node-only settings (no effect on the numbers): transport, flow control, start-up.
SPECS += (
    Spec("block_size", 20, "Desired samples per published block (20 rows: one Ethernet frame; a larger block goes in "
         "fragments, and across a lossy link a lost fragment costs the whole block)", (TRAJ,), 1, 100000,
         read_only=True),
    Spec("lookahead_blocks", 50, "Blocks published ahead of the plant's clock", (TRAJ,), 1, 1000, read_only=True),
    Spec("clock_every", 10, "Publish /clock every this many samples", (PLANT,), 1, 1000000),
    Spec("startup_timeout", 60.0, "Wall seconds the plant waits for the controllers to connect", (PLANT,), 0.0, 3600.0,
         low_open=True),
    Spec("wait_for_nodes", [""], "Further nodes (e.g. mcap_recorder) that must subscribe before sample 0: the plant "
         "waits for them on joint_states and feedforward/estimates, a controller on every topic it publishes",
         (PLANT, PD, FF), read_only=True),
)
# The recorder and the player (no effect on the numbers).
SPECS += (
    Spec("output", "", "Bag directory to write (<dir>/metadata.yaml, <dir>/<dir>_0.mcap); empty: rosbag2_<date>-<time>",
         (RECORDER,), read_only=True),
    Spec("topics", [""], "Topics to record or play (relative names resolve in the node's namespace); empty: the "
         "recorder takes every topic of the graph, /clock, /diagnostics and /parameter_events, the player every topic "
         "of the bag", (RECORDER, PLAYER), read_only=True),
    Spec("nodes", [""], "Nodes (in the recorder's namespace) whose parameters are stored at start; empty: the graph's",
         (RECORDER,), read_only=True),
    Spec("scenario", "", "Scenario name stored in the bag (custom_data)", (RECORDER,), read_only=True),
    Spec("overwrite", False, "Replace a bag already in `output`", (RECORDER,), read_only=True),
    Spec("chunk_size", 1 << 20, "Bytes per MCAP chunk (a chunk is written when full)", (RECORDER,), 1024, 1 << 30,
         read_only=True),
    Spec("flush_period", 1.0, "Write a partly filled chunk once it is this many wall s old", (RECORDER,), 0.01, 3600.0,
         read_only=True),
    Spec("drain_idle", 0.5, "On stop: close once nothing arrived for this many wall s (and every final sample is in)",
         (RECORDER,), 0.0, 3600.0),
    Spec("drain_max", 10.0, "On stop: close after at most this many wall s", (RECORDER,), 0.0, 3600.0),
    Spec("stop_at_end", True, "Close the bag and exit once the plant reports the end of the run and the last sample of "
         "every topic is in", (RECORDER,)),
    Spec("bag", "", "Bag directory or .mcap file to play", (PLAYER,), read_only=True),
    Spec("rate", 1.0, "Speed factor over the recorded (simulated) time; 0 = as fast as possible", (PLAYER,), 0.0, 1e6,
         read_only=True),
    Spec("start_offset", 0.0, "Skip the first this many recorded seconds", (PLAYER,), 0.0, 1e9, read_only=True),
    Spec("loop", False, "Start over at the end", (PLAYER,)),
    Spec("clock", True, "Publish /clock from the log times when the bag's /clock is not played", (PLAYER,),
         read_only=True),
    Spec("wait_for_subscribers", 0, "Before the first message, wait until every topic has this many subscribers "
         "(10 s at most)", (PLAYER,), 0, 1000, read_only=True),
    Spec("wait_for_topics", [""], "Before the first message, also wait (10 s at most) until each of these topics has "
         "a subscriber (replay --live: the live view's /parameter_events, which carry the run's true values)",
         (PLAYER,), read_only=True),
)
# The live view (nodes/live_view.py: the Foxglove WebSocket server; no effect on the numbers).
SPECS += (
    Spec("port", 8765, "TCP port of the Foxglove WebSocket server (0: any free port, printed at start)", (LIVE,), 0,
         65535, read_only=True),
    Spec("address", "127.0.0.1", "Address the Foxglove WebSocket server binds to (0.0.0.0: every interface)",
         (LIVE,), read_only=True),
    Spec("max_hz", 50.0, "At most this many messages per second per topic reach the clients, in wall time (the "
         "newest message of each topic at each tick) and in simulated time", (LIVE,), 0.0, 10000.0, low_open=True),
    Spec("parameter_nodes", [""], "Nodes (in the live view's namespace) whose parameters the Foxglove Parameters "
         "panel shows and sets; empty: the controllers and the live view", (LIVE,), read_only=True),
)
BY_NAME: dict[str, Spec] = {s.name: s for s in SPECS}
TEMPLATES: tuple[Spec, ...] = tuple(s for s in SPECS if s.template)
_TEMPLATE_NAMES = [(s, re.compile(s.name.replace(".", r"\.").replace("<n>", "(?P<n>[1-9][0-9]*)")
                                  .replace("<i>", "(?P<i>[12])"))) for s in TEMPLATES]


def specs_for(node: str) -> list[Spec]:
    """The parameters `node` always declares (the templates are resolved by dependent_specs)."""
    return [s for s in SPECS if node in s.nodes and not s.template]


def segment_name(n: int, key: str) -> str:
    """The name of parameter `key` (e.g. joint1.amplitudes) of trajectory segment n (from 1)."""
    return f"{SEGMENT_PREFIX}{n}.{key}"


def dependent_specs(node: str, values: dict) -> list[Spec]:
    """The parameters `node` declares on top of specs_for(node), given those values: the parameters of each
    trajectory segment of values["trajectory.types"], resolved."""
    out = []
    for n, kind in enumerate(values.get("trajectory.types") or [], 1):
        own = [t for t in TEMPLATES if kind in t.segment_types and node in t.nodes]
        out += [t.resolve(n) for t in own if "<i>" not in t.name]
        out += [t.resolve(n, i) for i in (1, 2) for t in own if "<i>" in t.name]  # joint by joint
    return out


def spec_of(name: str) -> Spec | None:
    """The Spec of a parameter name, a template resolved (trajectory.segment2.file); None if there is none."""
    spec = BY_NAME.get(name)
    if spec is not None and not spec.template:
        return spec
    for t, pattern in _TEMPLATE_NAMES:
        m = pattern.fullmatch(name)
        if m:
            return t.resolve(int(m["n"]), int(m["i"]) if "i" in m.groupdict() else None)
    return None


def defaults() -> dict[str, object]:
    return {s.name: s.default for s in SPECS if not s.template}
