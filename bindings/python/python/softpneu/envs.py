"""Gymnasium environments over the softpneu Rust core (one class per registered id)."""

from __future__ import annotations

import copy
import dataclasses
import threading
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.envs.registration import EnvSpec

from . import _augment, _config
from ._softpneu import NativeEnv, env_specs
from .exceptions import CorruptStateError, StateError


def _box(bounds: tuple[list[float], list[float], list[str], list[str]], dtype: Any) -> spaces.Box:
    low, high, _, _ = bounds
    return spaces.Box(low=np.asarray(low, dtype=dtype), high=np.asarray(high, dtype=dtype), dtype=dtype)


class SoftpneuEnv(gym.Env):
    """Base of the softpneu environments; subclasses set the built-in scenario.

    Arguments common to every env:

    | argument | type | default | meaning |
    |---|---|---|---|
    | ``scenario`` | ``str`` path, ``dict`` or ``None`` | the env's built-in scenario | a TOML file, or a dict of overrides by dotted field path (``{"controller.deadzone_kpa": 0.0}``) applied to the built-in one |
    | ``action_mode`` | ``"pressure"`` or ``"valve"`` | the scenario's (``"pressure"``) | pressure setpoints to the embedded controller, or PWM duties per valve (ExtenSA only) |
    | ``render_mode`` | ``"rgb_array"`` or ``None`` | ``None`` | ``render()`` returns an ``H×W×3`` ``uint8`` picture of the arm |
    | ``normalize_actions`` | ``bool`` | ``True`` | actions in [−1, 1] mapped affinely onto the physical bounds (``physical_action_space``); ``False``: physical units |
    | ``normalize_observations`` | ``bool`` or ``None`` | ``None``: the scenario's ``task.observation`` (``"raw"``) | ``True``: each observation entry mapped affinely so that its nominal range is [−1, 1] (pressures: the setpoint range; lengths: the bellows' hard limits; angles: ±``task.reach_alpha_max_deg``), the same as ``scenario={"task.observation": "normalized"}``; ``False``: rad, m, kPa. Normalised values leave [−1, 1] where a sensor reads beyond the nominal range (noise, overshoot, a bend past the Reach cap); ``observation_space`` holds the sensors' full ranges mapped the same way, and every observation lies inside it |
    | ``clip_actions`` | ``bool`` | ``False`` | ``True``: finite actions outside ``action_space`` are clipped to its bounds instead of raising (NaN/inf and wrong shapes still raise) |
    | ``privileged_info`` | ``bool`` | ``False`` | ``True``: ``info["privileged"]`` after every reset and step, the float64 vector of ``privileged()`` |
    | ``history`` | ``int`` 1–64 | ``1`` | the observation is the last ``history`` observations, oldest first, concatenated (after a reset, the first one repeated) |
    | ``last_action`` | ``bool`` | ``False`` | ``True``: the action of the last step (as given, in ``action_space``'s units; zero after a reset) is appended to the observation |

    ``privileged()`` returns what partial observability hides, for the critic of an asymmetric
    actor–critic or an estimator's labels (never part of the observation): the episode's
    randomised scenario values, then the true plant state (chamber gauge pressures and air
    masses, the arm's generalised coordinates and velocities, the material's hidden creep,
    slip, drift and loss states, the payload), named in order by ``privileged_names``.

    ``obs_layout`` gives where each block of the observation sits, by name → ``slice``
    (``obs[env.unwrapped.obs_layout["pose"]]``; ``softpneu.obs_layout(env_id)`` without an env):
    ExtenSA ``pose``, ``pressures``, ``target_pose``; BHA ``lengths``, ``pressures``,
    ``target_lengths``; with ``history`` the newest observation's, and ``last_action``.

    ``reset(options=...)`` accepts ``payload_kg`` (the payload at reset; the arm starts in
    equilibrium under it), for the ExtenSA ``target_alpha_deg``, ``target_beta_deg`` and
    ``target_length_m`` together, for the BHA ``target_chamber_length_m`` (9 values or 3×3).

    With ``normalize_actions=True`` (the default, gymnasium's recommendation) action entry i
    means ``low_i + (a_i + 1)/2 · (high_i − low_i)`` in the units of ``physical_action_space``.
    Out-of-range (unless ``clip_actions=True``), NaN/inf and wrongly shaped actions raise an
    ``ActionError`` and leave the env unchanged.

    The episode length is the scenario's ``task.episode_s`` over its control period: the env
    truncates there itself (``gym.make`` adds no ``TimeLimit``, so a scenario override of
    ``task.episode_s`` gives episodes of that length, as in ``softpneu.evaluate``), and
    ``env.spec.max_episode_steps`` and ``env.unwrapped.max_episode_steps`` say how many steps
    that is. ``gym.make(..., max_episode_steps=k)`` still cuts episodes at k steps.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 25}
    #: The built-in scenario; set on each registered class from the Rust registry (below).
    _SCENARIO: str | None = None
    #: The registered id (set with ``_SCENARIO``).
    _ID: str | None = None

    def __init__(
        self,
        scenario: _config.ScenarioArg = None,
        action_mode: str | None = None,
        render_mode: str | None = None,
        normalize_actions: bool = True,
        normalize_observations: bool | None = None,
        clip_actions: bool = False,
        privileged_info: bool = False,
        history: int = 1,
        last_action: bool = False,
    ):
        super().__init__()
        history, last_action = _augment.check(type(self).__name__, history, last_action)
        for name, flag in (
            ("normalize_actions", normalize_actions),
            ("clip_actions", clip_actions),
            ("privileged_info", privileged_info),
        ):
            _config.flag(type(self).__name__, name, flag)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise _config.unknown_argument_choice(
                type(self).__name__, "render_mode", render_mode, [*self.metadata["render_modes"], None]
            )
        source, overrides = _config.resolve(
            type(self).__name__, self._SCENARIO, scenario, action_mode, normalize_observations
        )
        native = NativeEnv(source, overrides, self._env())
        args = (scenario, action_mode, render_mode, bool(normalize_actions), bool(clip_actions), bool(privileged_info))
        self._setup((*args, history, last_action), native)

    @classmethod
    def _env(cls) -> tuple[str, str] | None:
        """(id, built-in scenario) of a registered class: a scenario file or overrides given to it
        must keep its robot and task (a ``ScenarioError`` otherwise)."""
        return (cls._ID, cls._SCENARIO) if cls._ID is not None and cls._SCENARIO is not None else None

    def _setup(self, args: tuple[Any, ...], native: NativeEnv) -> None:
        """The part of construction after the scenario is loaded (shared with unpickling)."""
        scenario, action_mode, render_mode, normalize_actions, clip_actions, privileged_info, history, last_action = (
            args
        )
        self._args = args
        self._clip = clip_actions
        self._privileged = privileged_info
        self._native = native
        # Stepping one env from several threads at once is serialised (the native env releases
        # the GIL while it steps; a second caller waits instead of failing with "Already borrowed").
        self._lock = threading.Lock()
        self.render_mode = render_mode
        low, high, names, _ = self._native.action_space()
        self._actions = _config.ActionForm(low, high, normalize_actions)
        # The native env checks and maps the action itself (see ``step``).
        self._native.normalize = bool(normalize_actions)
        self.physical_action_space = _box(self._native.action_space(), np.float64)
        self.action_space = self._actions.space()
        self.observation_space = _box(self._native.observation_space(), np.float32)
        self._augment = _augment.Augment(
            history, last_action, 1, self.observation_space.shape[0], self.action_space.shape[0]
        )
        if self._augment.active:
            olow, ohigh = self._augment.bounds(
                self.observation_space.low, self.observation_space.high, self.action_space.low, self.action_space.high
            )
            self.observation_space = spaces.Box(olow, ohigh, dtype=np.float32)
        self.action_names = names
        self.observation_names = self._augment.names(self._native.observation_space()[2], names)
        #: Where each block of the observation sits, by name → ``slice`` (``obs[layout["pose"]]``):
        #: ExtenSA ``pose`` (IMU u, v in rad, wire length L in m), ``pressures`` (kPa gauge),
        #: ``target_pose`` (u*, v*, L*); BHA ``lengths`` (m), ``pressures``, ``target_lengths``;
        #: the bench ``pressures``. With ``history`` the slices index the newest observation;
        #: with ``last_action`` there is a ``last_action`` block.
        self.obs_layout = self._augment.layout(
            self._native.obs_layout(), len(self._native.observation_space()[0]), self.action_space.shape[0]
        )
        self.robot = self._native.robot
        self.dt = self._native.control_period_s
        #: Steps per episode: the scenario's ``task.episode_s`` over its control period.
        self.max_episode_steps = int(self._native.episode_steps)
        #: The names of ``privileged()``'s entries, in order.
        self.privileged_names = self._native.privileged_names()
        self._closed = False

    @property
    def spec(self) -> EnvSpec | None:
        """The spec ``gym.make`` gave the env, with ``max_episode_steps`` that of its scenario
        (the ids are registered without one: the env truncates its episodes itself)."""
        return self.__dict__.get("_spec")

    @spec.setter
    def spec(self, value: EnvSpec | None) -> None:
        if value is not None and value.max_episode_steps is None:
            value = dataclasses.replace(value, max_episode_steps=self.__dict__.get("max_episode_steps"))
        self.__dict__["_spec"] = value

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        if seed is not None:
            seed = _config.seed("reset", seed)
        super().reset(seed=seed)
        self._check_open()
        if seed is None and not getattr(self, "_seeded", False):
            # Gymnasium's convention: an unseeded first reset draws its seed from np_random.
            seed = int(self.np_random.integers(0, 2**63 - 1))
        self._seeded = True
        kwargs = _config.reset_options(options, self.robot)
        with self._lock:
            out = self._native.reset(seed, **kwargs)
            if self._privileged:
                out[1]["privileged"] = self._native.privileged()
            if self._augment.active:
                out = (self._augment.reset(out[0][None])[0], out[1])
        return out

    def privileged(self) -> np.ndarray:
        """The privileged information of the current state (float64, ``privileged_names``)."""
        self._check_open()
        with self._lock:
            return self._native.privileged()

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        # The per-step path, kept lean: the native env checks a 1-D float32/float64 action
        # (shape, NaN/inf, range: typed errors naming the entry), maps it from [-1, 1], steps
        # and builds ``info``, and returns gymnasium's 5-tuple with Python floats and bools.
        # Anything else (a list, float16, ints, a 2-D array) it hands back as None, and the
        # action is converted here with the same checks first.
        if self._closed:
            raise StateError("the env is closed")
        if self._clip:
            action = self._actions.clip(action, self.action_space)
        with self._lock:
            out = self._native.step(action)
            if out is None:
                out = self._native.step(self._actions.as_float64(action, self.action_space.shape))
                assert out is not None, "a 1-D float64 action is the native step's own form"
            if self._privileged:
                out[4]["privileged"] = self._native.privileged()
            if self._augment.active:
                a = np.asarray(action, np.float32).reshape(1, -1)
                out = (self._augment.step(out[0][None], a)[0], *out[1:])
        return out

    def render(self) -> Any:
        if self.render_mode != "rgb_array":
            return None
        from .render import draw

        return draw(self._native.render_geometry(24), target=self._render_target())

    def _render_target(self) -> dict[str, Any] | None:
        """What the picture shows as the target, from the last ``info``: the ExtenSA's target
        pose as a tip point, the BHA's chamber lengths and their targets."""
        from .render import target_tip

        info = self._native.last_info
        if not info:
            # A copy (pickle, deepcopy) before its first step draws the target its original drew.
            return getattr(self, "_copied_target", None)
        if "target_chamber_length_m" in info:
            return {
                "chamber_length_m": info["chamber_length_m"],
                "target_chamber_length_m": info["target_chamber_length_m"],
            }
        if "target_alpha_deg" in info:
            return {"tip_m": target_tip(info["target_alpha_deg"], info["target_beta_deg"], info["target_length_m"])}
        return None

    def close(self) -> None:
        self._closed = True

    def _check_open(self) -> None:
        if self._closed:
            raise StateError("the env is closed")

    # Pickling and deepcopy: the constructor arguments, the resolved scenario (so that a copy
    # never re-reads a file that may have changed or gone) and the complete Rust state.
    def __getstate__(self) -> dict[str, Any]:
        return {
            "args": copy.deepcopy(self._args),
            "scenario": self._native.resolved_scenario(),
            "state": self._native.get_state(),
            "np_random": self._np_random,
            "seeded": getattr(self, "_seeded", False),
            "closed": self._closed,
            "spec": getattr(self, "spec", None),
            "augment": self._augment.state(),
            "render_target": self._render_target(),
        }

    def __setstate__(self, d: dict[str, Any]) -> None:
        try:
            args = tuple(d["args"])
            if len(args) != 8 or not isinstance(d["scenario"], str):
                raise ValueError(len(args))
        except (KeyError, TypeError, ValueError):
            err = CorruptStateError("a pickled softpneu env whose state is not one __getstate__ wrote")
            err.reason = "its arguments or scenario do not fit together"
            raise err from None
        gym.Env.__init__(self)
        self._setup(args, NativeEnv.from_resolved(d["scenario"]))
        self._native.set_state(d["state"])
        self._augment.restore(d["augment"])
        self._copied_target = d.get("render_target")
        self._np_random = d["np_random"]
        self._seeded = d["seeded"]
        self._closed = d["closed"]
        if d["spec"] is not None:
            self.spec = d["spec"]


class ExtenSAReach(SoftpneuEnv):
    """
    ## Description
    The six-bellows extensible soft arm ExtenSA (Chen et al.) hangs from its base and is driven by
    an embedded pneumatic platform: 12 on-off valves at ≤ 350 Hz on 2 m tubes, a 1 kHz
    controller with a 2 kPa deadzone, +200 kPa supply and −90 kPa vacuum. Each episode draws a
    target tip direction and length (α*, β*, L*) in the reachable workspace; reach it.
    Bellows hysteresis, creep and manufacturing spread, sensor noise and delays are simulated.

    ## Action Space
    ``Box(-1, 1, (6,), float32)``, mapped onto pressure setpoints in kPa gauge in [−90, 200]
    (``physical_action_space``) for the embedded controller (``action_mode="pressure"``). With
    ``action_mode="valve"``: ``Box(-1, 1, (12,))`` onto PWM duties in [0, 1], inlet then outlet
    valve of each bellows. ``normalize_actions=False`` takes the physical values directly.
    Out-of-bounds, NaN/inf or wrongly shaped actions raise an ``ActionError`` and leave the env
    unchanged (no clipping).

    ## Observation Space
    ``Box(12,)`` float32:

    | index | observation | unit |
    |---|---|---|
    | 0, 1 | IMU bending u = α cos β, v = α sin β | rad |
    | 2 | wire-sensor length L | m |
    | 3–8 | pressure sensors of bellows 0–5 (θ = 0, 60°, …) | kPa gauge |
    | 9, 10 | target u*, v* | rad |
    | 11 | target length L* | m |

    ## Rewards
    ``reward = reward_angle + reward_length + reward_air``, each term in ``info``:
    ``reward_angle = −1/rad · |(u, v) − (u*, v*)|`` (true pose), ``reward_length = −10/m · |L − L*|``,
    ``reward_air = −w · g of air from the supply in the step`` (w = 0 by default).

    ## Starting State
    Chambers at atmosphere, valves shut, the arm hanging at rest in static equilibrium
    (L ≈ 0.40 m, α ≈ 0), creep relaxed. The target is drawn uniformly over the cap α ≤ 60° and
    L ∈ [0.28, 0.45] m, kept only if the paper model's pressures for it lie 10 kPa inside the limits.

    ## Episode End
    Never terminates (the arm has no failure state); truncated after {max_episode_steps} steps ({episode_s} s).
    ``info["is_success"]``: the tip direction within ``task.success_angle_deg`` (2°) and the
    length within ``task.success_length_m`` (5 mm) of the reference at the step; an episode
    succeeds when its last step does.

    ## Arguments
    See ``SoftpneuEnv``: ``scenario``, ``action_mode``, ``render_mode``. ``info`` carries
    ``alpha_deg``, ``beta_deg``, ``length_m``, ``pressure_kpa`` (6), ``payload_kg``,
    ``tip_force_n`` (the payload's force on its hook), ``hook_position_m`` and
    ``payload_position_m`` (3-vectors, base frame, m: the payload swings below its hook),
    ``push_force_n``, the targets and the reward terms.

    ## Version History
    * v1 (2026-12-24): the dynamics as shipped (dynamics digest {digest}): the segmented lines
      with Reynolds-dependent friction, chamber heat transfer, the on-off controller's relay law,
      pose-dependent inertia, the hooked payload and the linearly implicit mechanics
      (CHANGELOG.md's env version history); ``info["is_success"]``.
    * v0 (2026-12-12): initial release; retired (its dynamics changed without a version bump).
    """


class ExtenSATrack(SoftpneuEnv):
    """
    ## Description
    ExtenSA (see ``ExtenSAReach``) tracking a sinusoidal bending angle as in the paper's Fig. 7:
    α*(t) = 40° + 20° sin(2πt / 20 s) at β* = 0, L* = 0.35 m.

    ## Action Space
    As ``ExtenSAReach``: ``Box(6,)`` setpoints in kPa gauge (or ``Box(12,)`` duties).

    ## Observation Space
    As ``ExtenSAReach``; indices 9–11 carry the current reference (u*, v*, L*).

    ## Rewards
    ``reward_angle + reward_length + reward_air`` against the moving reference (see ``ExtenSAReach``).

    ## Starting State
    The hanging rest pose; the reference starts at its centre, 40°.

    ## Episode End
    Never terminates; truncated after {max_episode_steps} steps ({episode_s} s).
    ``info["is_success"]``: the tip direction within ``task.success_angle_deg`` (2°) and the
    length within ``task.success_length_m`` (5 mm) of the reference at the step; an episode
    succeeds when its last step does.

    ## Arguments
    See ``SoftpneuEnv``; the period and amplitude are ``task.track_period_s`` and
    ``task.track_amplitude_deg`` in ``scenario``.

    ## Version History
    * v1 (2026-12-24): the dynamics as shipped (dynamics digest {digest}): the segmented lines
      with Reynolds-dependent friction, chamber heat transfer, the on-off controller's relay law,
      pose-dependent inertia, the hooked payload and the linearly implicit mechanics
      (CHANGELOG.md's env version history); ``info["is_success"]``.
    * v0 (2026-12-12): initial release; retired (its dynamics changed without a version bump).
    """


class ExtenSAHold(SoftpneuEnv):
    """
    ## Description
    ExtenSA (see ``ExtenSAReach``) holding the paper's posture α* = 57°, β* = 0, L* = 0.35 m
    while a payload of random mass (0.2–1.5 kg) is hung at a random time (10–25 s) and removed
    later (40–55 s). Under the 2 kPa deadzone the closed chambers' pressures drift with the load.

    ## Action Space
    As ``ExtenSAReach``.

    ## Observation Space
    As ``ExtenSAReach`` (the payload is not observed; ``info["payload_kg"]`` is the truth).

    ## Rewards
    ``reward_angle + reward_length + reward_air`` against the fixed posture.

    ## Starting State
    The hanging rest pose without payload.

    ## Episode End
    Never terminates; truncated after {max_episode_steps} steps ({episode_s} s).
    ``info["is_success"]``: the tip direction within ``task.success_angle_deg`` (2°) and the
    length within ``task.success_length_m`` (5 mm) of the reference at the step; an episode
    succeeds when its last step does.

    ## Arguments
    See ``SoftpneuEnv``; payload times and masses are ``payload.events`` in ``scenario``.

    ## Version History
    * v1 (2026-12-24): the dynamics as shipped (dynamics digest {digest}): the segmented lines
      with Reynolds-dependent friction, chamber heat transfer, the on-off controller's relay law,
      pose-dependent inertia, the hooked payload and the linearly implicit mechanics
      (CHANGELOG.md's env version history); ``info["is_success"]``.
    * v0 (2026-12-12): initial release; retired (its dynamics changed without a version bump).
    """


class ExtenSAEstimate(SoftpneuEnv):
    """
    ## Description
    ExtenSA (see ``ExtenSAReach``) holding α* = 57°, L* = 0.35 m while a payload of random mass
    (0.2–2 kg) is hung at a random time (15–30 s); the agent also estimates the payload's mass.

    ## Action Space
    ``Box(-1, 1, (7,))``: six setpoints (onto [−90, 200] kPa gauge) and the mass estimate
    (onto [0, 5] kg).

    ## Observation Space
    As ``ExtenSAReach``.

    ## Rewards
    ``reward_angle + reward_length + reward_air + reward_estimate`` with
    ``reward_estimate = −1/kg · |m̂ − m|``; ``info["mass_estimate_kg"]`` echoes the estimate.

    ## Starting State
    The hanging rest pose without payload.

    ## Episode End
    Never terminates; truncated after {max_episode_steps} steps ({episode_s} s).
    ``info["is_success"]``: as ``ExtenSAReach``, and the mass estimate within
    ``task.success_mass_kg`` (0.1 kg) of the payload; an episode succeeds when its last step does.

    ## Arguments
    See ``SoftpneuEnv``.

    ## Version History
    * v1 (2026-12-24): the dynamics as shipped (dynamics digest {digest}): the segmented lines
      with Reynolds-dependent friction, chamber heat transfer, the on-off controller's relay law,
      pose-dependent inertia, the hooked payload and the linearly implicit mechanics
      (CHANGELOG.md's env version history); ``info["is_success"]``.
    * v0 (2026-12-12): initial release; retired (its dynamics changed without a version bump).
    """


class BHAReach(SoftpneuEnv):
    """
    ## Description
    Festo's Bionic Handling Assistant (Queißer et al.): three segments of three chambers on
    proportional pressure valves, standing on its base, slow (lengths settle in ≈ 15–20 s),
    noisy, delayed and visco-elastic, with a material that drifts with use. Reach random target
    chamber lengths; every target is the equilibrium of some admissible pressures.

    ## Action Space
    ``Box(-1, 1, (9,))`` mapped onto pressure setpoints in kPa gauge: chambers 0–2 of segment 1
    onto [0, 80], of segment 2 onto [0, 100], of segment 3 onto [0, 120] (800 / 1000 / 1200 mbar).

    ## Observation Space
    ``Box(27,)`` float32:

    | index | observation | unit |
    |---|---|---|
    | 0–8 | cable-potentiometer chamber lengths (segment-major) | m |
    | 9–17 | valve pressure sensors | kPa gauge |
    | 18–26 | target chamber lengths | m |

    ## Rewards
    ``reward = reward_length + reward_time + reward_air``: ``reward_length = −10/m · mean |l − l*|``,
    ``reward_time = −0.1`` per step while any chamber is outside the tube ε = 3.5 mm
    (``info["converged"]``), the paper's convergence-time metric.

    ## Starting State
    All chambers at atmosphere, the trunk at rest in equilibrium under its weight.

    ## Episode End
    Never terminates; truncated after {max_episode_steps} steps ({episode_s} s).
    ``info["is_success"]``: every chamber within ``task.tube_m`` (3.5 mm) of its target
    (``info["converged"]``) at the step; an episode succeeds when its last step does.

    ## Arguments
    See ``SoftpneuEnv`` (``action_mode`` must stay ``"pressure"``: the BHA's valves are
    proportional). ``info`` carries ``chamber_length_m`` (3×3), ``pressure_mbar`` (3×3),
    ``push_force_n``, ``target_chamber_length_m`` (3×3), ``converged`` and the reward terms.

    ## Version History
    * v2 (2026-12-24): the dynamics as shipped (dynamics digest {digest}): the 5 ms linearly
      implicit mechanics, pose-dependent inertia, the hand (CHANGELOG.md's env version history);
      ``info["is_success"]``.
    * v1: never this task: the id was BHA-Reach at a 100 ms control period, now
      ``BHA-Reach-100ms-v0`` (``softpneu/BHA-Reach-v1`` raises an error saying so).
    * v0 (2026-12-12): initial release; retired (its dynamics changed without a version bump).
    """


class BHACompliant(SoftpneuEnv):
    """
    ## Description
    The BHA (see ``BHAReach``) moved twice by a person's hand at its tip, as in the paper's
    Fig. 8: the hand grips the tip at a random time in 9–13 s and carries it 15 cm sideways
    (grip 0.3 s, move 1.5 s, hold 3.5 s, release 1 s), then again in a perpendicular direction,
    gripping in 43–47 s. The hand is an impedance (300 N/m, 10 N·s/m, at most 20 N): a stiff
    controller meets a larger force, a compliant one follows with little. A compliant
    controller yields to the hand and then holds the posture it leaves.

    ## Action Space
    As ``BHAReach``.

    ## Observation Space
    As ``BHAReach``; indices 18–26 hold the posture to keep (the lengths at the last release).

    ## Rewards
    While the hand acts, ``reward_interaction = +1/W · F · ẋ`` (the power the hand delivers:
    yielding; ``info["push_power_w"]`` holds the power itself, W, whatever the weight;
    ``info["hand_force_n"]`` and ``info["hand_work_j"]`` the hand's force and its work since
    reset); otherwise ``reward_hold = −10/m · mean |l − l_release|``; plus ``reward_air``.

    ## Starting State
    As ``BHAReach``. The first posture to hold is drawn as ``BHAReach`` draws its targets (the
    equilibrium of uniformly drawn admissible pressures): the arm has 9–13 s to reach it before
    the hand first grips. The paper's Fig. 8 holds the relaxed rest pose instead; there the
    zero action (every chamber at atmosphere) yields freely and springs back, the ideal
    compliant controller, so the task would not tell controllers apart.

    ## Episode End
    Never terminates; truncated after {max_episode_steps} steps ({episode_s} s).
    ``info["is_success"]``: no hand acting and every chamber within ``task.tube_m`` (3.5 mm) of
    the posture to hold at the step; an episode succeeds when its last step does.

    ## Arguments
    See ``SoftpneuEnv``; the hand is ``hand`` (its ``moves``) in ``scenario``.

    ## Version History
    * v1 (2026-12-24): the dynamics as shipped (dynamics digest {digest}): the 5 ms linearly
      implicit mechanics, pose-dependent inertia, the hand as an impedance; the first posture
      to hold is drawn (v0 held the relaxed rest pose, where the zero action scored best);
      ``info["is_success"]``.
    * v0 (2026-12-12): initial release; retired (its dynamics changed without a version bump).
    """


def _at_100ms(base: type[SoftpneuEnv], history: str) -> str:
    """The docstring of ``base``'s task at a 100 ms control period."""
    name = base.__name__
    return f"""
    ## Description
    ``{name}`` on a 100 ms control period: the same plant, task, reward terms and episodes,
    one action every 100 ms instead of every 10 ms (the physics keeps its substep, the
    embedded controller its loop, the sensors their rates). At 10 ms white exploration noise
    averages out in the pneumatics (the chambers fill through their tubes over hundreds of
    ms; the BHA's trunk settles in 15–20 s) and an action's effect on the reward spreads over
    tens to thousands of steps, so standard RL algorithms barely learn the paper's period
    (docs/rl.md has the evidence and the reference scores). The papers' controllers run
    at either period.

    ## Action Space
    As ``{name}``.

    ## Observation Space
    As ``{name}``.

    ## Rewards
    As ``{name}``, per 100 ms step.

    ## Starting State
    As ``{name}``.

    ## Episode End
    Never terminates; truncated after {{max_episode_steps}} steps ({{episode_s}} s).
    ``info["is_success"]`` as ``{name}``.

    ## Arguments
    See ``SoftpneuEnv`` and ``{name}``.

    ## Version History
{history}
    """


_NEW = "    * v0 (2026-12-24): initial release (dynamics digest {digest})."


class ExtenSAReach100ms(ExtenSAReach):
    __doc__ = _at_100ms(ExtenSAReach, _NEW)


class ExtenSATrack100ms(ExtenSATrack):
    __doc__ = _at_100ms(ExtenSATrack, _NEW)


class ExtenSAHold100ms(ExtenSAHold):
    __doc__ = _at_100ms(ExtenSAHold, _NEW)


class ExtenSAEstimate100ms(ExtenSAEstimate):
    __doc__ = _at_100ms(ExtenSAEstimate, _NEW)


class BHAReach100ms(BHAReach):
    __doc__ = _at_100ms(
        BHAReach,
        "    * v0 (2026-12-24): the task that was ``BHA-Reach-v1`` (2026-12-18), renamed after its period;\n"
        "      the dynamics as shipped (dynamics digest {digest}).",
    )


class BHACompliant100ms(BHACompliant):
    __doc__ = _at_100ms(BHACompliant, _NEW)


def _bind_registry() -> None:
    """Gives every registered env class its built-in scenario and its docstring the episode
    length, from the Rust registry (``softpneu::envs::registry::ENVS``): written down once, there."""
    for spec in env_specs():
        cls = globals()[spec["class"]]
        cls._SCENARIO = spec["scenario"]
        cls._ID = spec["id"]
        cls.__doc__ = (cls.__doc__ or "").replace("{max_episode_steps}", str(spec["max_episode_steps"]))
        cls.__doc__ = cls.__doc__.replace("{episode_s}", f"{spec['episode_s']:g}")
        cls.__doc__ = cls.__doc__.replace("{digest}", spec["digest"])


_bind_registry()
