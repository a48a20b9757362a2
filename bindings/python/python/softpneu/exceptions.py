"""Exceptions raised by softpneu, one class per error of the Rust core.

The classes are created once by the extension (``softpneu._softpneu``), one per variant of the
Rust error, each subclassing its kind, all under :class:`SoftpneuError`::

    SoftpneuError
    ├── ScenarioError (ValueError)       a scenario that cannot be used
    │   ├── ScenarioFileError (OSError), ScenarioSyntaxError, UnknownFieldError (KeyError),
    │   └── WrongTypeError, OutOfRangeError, UnknownChoiceError, InconsistentError,
    │       BadDistributionError, IncludeError
    ├── ActionError (ValueError)         an action that cannot be applied; the env is unchanged
    │   └── ActionShapeError, ActionNotFiniteError, ActionOutOfRangeError
    ├── StateError (RuntimeError)        a state that does not fit the call
    │   └── StateMismatchError, NotResetError, CorruptStateError
    ├── NumericalError (ArithmeticError) the integration produced a non-finite value
    ├── ArgumentError (ValueError)       a function argument outside what the function accepts
    │   └── ArgumentOutOfRangeError, UnknownArgumentChoiceError, InvalidArgumentError
    ├── OutputError (OSError)            a table or figure that cannot be written
    ├── LogError (ValueError)            a log that softpneu.fit cannot replay (file, column, row)
    ├── ResourceError (RuntimeError)     a thread pool or memory that could not be had
    ├── InternalError (RuntimeError)     a bug (a Rust panic caught at the boundary)
    └── PolicyError (RuntimeError)       a policy under evaluation that failed

Every exception carries the structured fields of its Rust error as attributes: scenario errors
``file`` and ``path`` and, where they apply, ``value``, ``min``, ``max``, ``fields``; action errors
``index``, ``name``, ``value``, ``min``, ``max`` or ``expected``/``got``; argument errors
``function``, ``argument`` and ``value``, ``min``, ``max`` or ``reason``; numerical errors
``time_s``. Each class's docstring lists its own. Ctrl-C during a long call raises
``KeyboardInterrupt`` as usual.
"""

from __future__ import annotations

from ._softpneu import (
    ActionError,
    ActionNotFiniteError,
    ActionOutOfRangeError,
    ActionShapeError,
    ArgumentError,
    ArgumentOutOfRangeError,
    BadDistributionError,
    CorruptStateError,
    IncludeError,
    InconsistentError,
    InternalError,
    InvalidArgumentError,
    LogError,
    NotResetError,
    NumericalError,
    OutOfRangeError,
    OutputError,
    PolicyError,
    ResourceError,
    ScenarioError,
    ScenarioFileError,
    ScenarioSyntaxError,
    SoftpneuError,
    StateError,
    StateMismatchError,
    UnknownArgumentChoiceError,
    UnknownChoiceError,
    UnknownFieldError,
    WrongTypeError,
)

__all__ = [
    "SoftpneuError",
    "ScenarioError",
    "ScenarioFileError",
    "ScenarioSyntaxError",
    "UnknownFieldError",
    "WrongTypeError",
    "OutOfRangeError",
    "UnknownChoiceError",
    "InconsistentError",
    "BadDistributionError",
    "IncludeError",
    "ActionError",
    "ActionShapeError",
    "ActionNotFiniteError",
    "ActionOutOfRangeError",
    "StateError",
    "StateMismatchError",
    "NotResetError",
    "CorruptStateError",
    "NumericalError",
    "ArgumentError",
    "ArgumentOutOfRangeError",
    "UnknownArgumentChoiceError",
    "InvalidArgumentError",
    "LogError",
    "OutputError",
    "ResourceError",
    "InternalError",
    "PolicyError",
]
