"""Type stubs of the native module (the Rust core through pyo3)."""

from typing import Any

import numpy as np
import numpy.typing as npt

__version__: str

Bounds = tuple[list[float], list[float], list[str], list[str]]

# Exceptions (created once by the extension; softpneu.exceptions re-exports and documents them),
# with the fields each carries as attributes (an action error's `env`: its env in a batch, else None).

class SoftpneuError(Exception): ...

class ScenarioError(SoftpneuError, ValueError):
    file: str

class ScenarioFileError(ScenarioError, OSError):
    reason: str

class ScenarioSyntaxError(ScenarioError): ...

class UnknownFieldError(ScenarioError, KeyError):
    path: str

class WrongTypeError(ScenarioError):
    path: str
    expected: str
    found: str

class OutOfRangeError(ScenarioError):
    path: str
    value: float
    min: float
    max: float
    unit: str

class UnknownChoiceError(ScenarioError):
    path: str
    value: str
    allowed: str

class InconsistentError(ScenarioError):
    fields: list[str]

class BadDistributionError(ScenarioError):
    path: str

class IncludeError(ScenarioError):
    include: str

class ActionError(SoftpneuError, ValueError):
    env: int | None

class ActionShapeError(ActionError):
    expected: int
    got: int

class ActionNotFiniteError(ActionError):
    index: int
    name: str
    value: float

class ActionOutOfRangeError(ActionError):
    index: int
    name: str
    value: float
    min: float
    max: float
    unit: str

class StateError(SoftpneuError, RuntimeError): ...

class StateMismatchError(StateError):
    reason: str

class NotResetError(StateError): ...

class CorruptStateError(StateError):
    reason: str

class NumericalError(SoftpneuError, ArithmeticError):
    time_s: float
    what: str
    value: float

class ArgumentError(SoftpneuError, ValueError):
    function: str
    argument: str

class ArgumentOutOfRangeError(ArgumentError):
    value: float
    min: float
    max: float
    unit: str

class UnknownArgumentChoiceError(ArgumentError):
    value: str
    allowed: str

class InvalidArgumentError(ArgumentError):
    reason: str

class OutputError(SoftpneuError, OSError):
    file: str
    reason: str

class LogError(SoftpneuError, ValueError):
    file: str
    column: str
    row: int
    reason: str

class ResourceError(SoftpneuError, RuntimeError):
    resource: str
    reason: str

class InternalError(SoftpneuError, RuntimeError): ...

class PolicyError(SoftpneuError, RuntimeError):
    policy: str
    env_id: str
    episode: int
    seed: int
    step: int

# The registry and the scenarios.

def env_specs() -> list[dict[str, Any]]: ...
def retired_envs() -> list[dict[str, str]]: ...
def normalized_score(env_id: str, episode_return: float) -> float: ...
def env_source(label: str) -> str: ...
def action_modes() -> list[str]: ...
def builtin_scenarios() -> list[str]: ...
def builtin_scenario(name: str) -> str: ...

class NativeEnv:
    def __init__(self, source: str, overrides: list[str] = ..., env: tuple[str, str] | None = None) -> None: ...
    def action_space(self) -> Bounds: ...
    def observation_space(self) -> Bounds: ...
    def obs_layout(self) -> list[tuple[str, int, int]]: ...
    @property
    def robot(self) -> str: ...
    @property
    def task(self) -> str: ...
    @property
    def control_period_s(self) -> float: ...
    @property
    def episode_steps(self) -> int: ...
    def privileged_names(self) -> list[str]: ...
    def privileged(self) -> npt.NDArray[np.float64]: ...
    @property
    def normalize(self) -> bool: ...
    @normalize.setter
    def normalize(self, normalize: bool) -> None: ...
    @property
    def last_info(self) -> dict[str, Any] | None: ...
    def reset(
        self,
        seed: int | None = None,
        target: tuple[float, float, float] | None = None,
        target_lengths: list[float] | None = None,
        payload_kg: float | None = None,
    ) -> tuple[npt.NDArray[np.float32], dict[str, Any]]: ...
    def step(
        self, action: npt.NDArray[np.float32] | npt.NDArray[np.float64]
    ) -> tuple[npt.NDArray[np.float32], float, bool, bool, dict[str, Any]] | None: ...
    def physical_action(
        self, action: npt.NDArray[np.float32] | npt.NDArray[np.float64]
    ) -> npt.NDArray[np.float64] | None: ...
    @staticmethod
    def from_resolved(text: str) -> NativeEnv: ...
    def resolved_scenario(self) -> str: ...
    def get_state(self) -> str: ...
    def set_state(self, state: str) -> None: ...
    def render_geometry(self, per_section: int) -> dict[str, Any]: ...

class NativeBatch:
    def __init__(
        self,
        source: str,
        num_envs: int,
        overrides: list[str] = ...,
        num_threads: int | None = None,
        env: tuple[str, str] | None = None,
    ) -> None: ...
    @staticmethod
    def from_resolved(text: str, num_envs: int, num_threads: int | None = None) -> NativeBatch: ...
    def resolved_scenario(self) -> str: ...
    def get_state(self) -> str: ...
    def set_state(self, state: str) -> None: ...
    @property
    def num_threads(self) -> int: ...
    @property
    def robot(self) -> str: ...
    @property
    def normalize(self) -> bool: ...
    @normalize.setter
    def normalize(self, normalize: bool) -> None: ...
    def obs_layout(self) -> list[tuple[str, int, int]]: ...
    def action_space(self) -> Bounds: ...
    def observation_space(self) -> Bounds: ...
    @property
    def num_envs(self) -> int: ...
    @property
    def control_period_s(self) -> float: ...
    @property
    def episode_steps(self) -> int: ...
    def privileged_names(self) -> list[str]: ...
    def privileged(self) -> npt.NDArray[np.float64]: ...
    def reset(
        self,
        seed: int | None = None,
        seeds: list[int] | None = None,
        mask: npt.NDArray[np.bool_] | None = None,
        target: tuple[float, float, float] | None = None,
        target_lengths: list[float] | None = None,
        payload_kg: float | None = None,
    ) -> tuple[npt.NDArray[np.float32], dict[str, Any]]: ...
    def step(
        self, actions: npt.NDArray[np.float64]
    ) -> tuple[
        npt.NDArray[np.float32], npt.NDArray[np.float64], npt.NDArray[np.bool_], npt.NDArray[np.bool_], dict[str, Any]
    ]: ...

class PaperModel:
    def __init__(
        self,
        area_cm2: float | None = None,
        stiffness_n_m: float | None = None,
        radius_m: float | None = None,
        free_length_m: float | None = None,
        bellows: int | None = None,
    ) -> None: ...
    def configuration(self, pressures_kpa: list[float]) -> tuple[float, float, float]: ...
    def pressures(self, alpha: float, beta: float, length: float) -> npt.NDArray[np.float64]: ...
    def direct_mass(self, pressures_kpa: list[float], alpha: float, length: float, g: float | None = None) -> float: ...
    def state_change_mass(
        self, alpha0: float, alpha_loaded: float, length0: float, g: float | None = None
    ) -> float: ...

class LoadEstimator:
    def __init__(self, model: PaperModel, window: int | None = None, g: float | None = None) -> None: ...
    def push(self, alpha: float, length: float, pressures_kpa: list[float]) -> None: ...
    def mark_free(self) -> None: ...
    def estimates(self) -> dict[str, float] | None: ...

class InverseEquilibriumModel:
    @staticmethod
    def fit(
        kind: str,
        lengths_m: npt.NDArray[np.float64],
        pressures_mbar: npt.NDArray[np.float64],
        p_max_mbar: float | None = None,
        hidden: int | None = None,
        ridge: float | None = None,
        seed: int | None = None,
    ) -> InverseEquilibriumModel: ...
    def predict(self, lengths_m: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]: ...

class LengthController:
    def __init__(
        self,
        models: list[InverseEquilibriumModel] | None,
        target_m: list[float],
        low_kpa: list[float],
        high_kpa: list[float],
        kp: float | None = None,
        ki: float | None = None,
        kd: float = 0.0,
    ) -> None: ...
    def act(self, lengths_m: list[float], dt: float) -> npt.NDArray[np.float64]: ...
    @property
    def target_m(self) -> list[float]: ...
    @target_m.setter
    def target_m(self, target: list[float]) -> None: ...
    def reset(self) -> None: ...

class CompliantController:
    def __init__(
        self,
        models: list[InverseEquilibriumModel],
        target_m: list[float],
        low_kpa: list[float],
        high_kpa: list[float],
        threshold_mbar: float,
        kp: float | None = None,
        ki: float | None = None,
        kd: float = 0.0,
    ) -> None: ...
    def act(
        self, lengths_m: list[float], pressures_kpa: list[float], dt: float
    ) -> tuple[npt.NDArray[np.float64], bool]: ...
    @property
    def target_m(self) -> list[float]: ...
    @property
    def threshold_mbar(self) -> float: ...

def cross_validate(
    kind: str,
    lengths_m: npt.NDArray[np.float64],
    pressures_mbar: npt.NDArray[np.float64],
    trials: list[int],
    p_max_mbar: float | None = None,
) -> tuple[float, float, float, float]: ...
def convergence_time(
    times: list[float], lengths: list[list[float]], target: list[float], eps: float
) -> float | None: ...
def threshold_from_resting_errors(errors: list[float]) -> float: ...

# The evaluation harness (softpneu.evaluation wraps these).

def baseline_names() -> list[tuple[str, str, str]]: ...
def compare_plan(
    function: str, envs: list[tuple[str, str, list[str], str]], policies: list[tuple[str, list[tuple[str, str]]]]
) -> list[tuple[int, int]]: ...
def evaluation_limits() -> tuple[int, int]: ...
def max_threads() -> int: ...
def fit_json(
    scenario: str,
    logs: list[str],
    params: list[str],
    overrides: list[str],
    starts: int | None,
    seed: int,
    loss: str,
    weights: list[tuple[str, float]],
    signals: list[str] | None,
    noise_samples: int | None,
    refits: int | None,
    bootstrap: int,
) -> str: ...
def evaluation_settings() -> list[tuple[str, float, float, float, str]]: ...

class NativeEvaluation:
    def __init__(
        self,
        source: str,
        overrides: list[str],
        episodes: int,
        seed: int,
        num_envs: int,
        tube_angle_deg: float | None = None,
        tube_length_mm: float | None = None,
        steady_fraction: float | None = None,
        estimate_settle_s: float | None = None,
        env: tuple[str, str] | None = None,
        num_threads: int | None = None,
        first_episode: int = 0,
        resolved: str | None = None,
    ) -> None: ...
    def metrics(self) -> list[tuple[str, str, str, str]]: ...
    def resolved_scenario(self) -> str: ...
    @property
    def episode_steps(self) -> int: ...
    @property
    def num_threads(self) -> int: ...
    @property
    def wave_first(self) -> int: ...
    @property
    def wave_len(self) -> int: ...
    @property
    def step_index(self) -> int: ...
    def seed_of(self, k: int) -> int: ...
    def next_wave(self) -> bool: ...
    def obs(self) -> npt.NDArray[np.float32]: ...
    def step(
        self, actions: npt.NDArray[np.float64], normalize: bool = False
    ) -> tuple[npt.NDArray[np.float32], bool]: ...
    def run_baseline(self, name: str) -> None: ...
    def result(self, env: str, policy: str) -> NativeResult: ...

class NativeResult:
    @staticmethod
    def concat(parts: list[NativeResult]) -> NativeResult: ...
    def metrics(self) -> list[tuple[str, str, str, str]]: ...
    @property
    def env(self) -> str: ...
    @property
    def policy(self) -> str: ...
    def records(self) -> list[dict[str, Any]]: ...
    def summary(self) -> dict[str, dict[str, Any]]: ...

def comparison_markdown(results: list[NativeResult]) -> str: ...
def comparison_csv(results: list[NativeResult]) -> str: ...
def comparison_episodes_csv(results: list[NativeResult]) -> str: ...
def comparison_figures(results: list[NativeResult], directory: str) -> list[str]: ...

# Sweeps (softpneu.sweep wraps these): axes are (field, values as TOML literals) per swept field.

def sweep_points(axes: list[tuple[str, list[str]]]) -> list[list[tuple[str, str]]]: ...
def sweep_markdown(
    axes: list[tuple[str, list[str]]], rows: list[tuple[list[tuple[str, str]], NativeResult]]
) -> str: ...
def sweep_csv(axes: list[tuple[str, list[str]]], rows: list[tuple[list[tuple[str, str]], NativeResult]]) -> str: ...
def sweep_figures(
    axes: list[tuple[str, list[str]]], rows: list[tuple[list[tuple[str, str]], NativeResult]], directory: str
) -> list[str]: ...
