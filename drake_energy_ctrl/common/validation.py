"""Checks of user-supplied parameters, with errors that name the field.

Every check raises ``ConfigError`` (a ``ValueError``) whose message is one line
naming the field and the value, e.g.
``controller.Kt: must be symmetric, got [[2000, 1, 0], [0, 2000, 0], [0, 0, 2000]]``.
The scenario loader and the systems' constructors share these checks, so a
wrong value is refused before anything runs.  A config dataclass's
``validate()`` names its own fields; ``within(prefix)`` adds the path of the
section it sits in.
"""

from __future__ import annotations

import contextlib
import difflib

import numpy as np


class ConfigError(ValueError):
    """A parameter is out of its allowed range; the message names the field."""


def _fmt(value) -> str:
    a = np.asarray(value)
    if a.dtype.kind in "fc":
        return np.array2string(a, precision=6, separator=", ", suppress_small=True).replace("\n", "")
    return repr(value)


def check_finite(name: str, value, shape=None) -> np.ndarray:
    """A finite float array of the given shape."""
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ConfigError(f"{name}: must be numbers, got {value!r}") from None
    if shape is not None and a.shape != tuple(shape):
        want = "x".join(str(s) for s in shape) if len(shape) > 1 else f"{shape[0]} values"
        raise ConfigError(f"{name}: must be {want}, got shape {a.shape} ({_fmt(value)})")
    if not np.all(np.isfinite(a)):
        raise ConfigError(f"{name}: must be finite, got {_fmt(value)}")
    return a


def check_positive(name: str, value, strict: bool = True) -> float:
    """A finite scalar > 0 (or >= 0 when ``strict`` is False)."""
    x = check_finite(name, value, shape=())
    if strict and not x > 0:
        raise ConfigError(f"{name}: must be > 0, got {float(x)!r}")
    if not strict and not x >= 0:
        raise ConfigError(f"{name}: must be >= 0, got {float(x)!r}")
    return float(x)


def check_stiffness(name: str, K, psd: bool = True, size: int = 3) -> np.ndarray:
    """A symmetric (and, if ``psd``, positive semi-definite) size x size matrix."""
    K = check_finite(name, K, shape=(size, size))
    if not np.allclose(K, K.T, rtol=1e-9, atol=1e-9):
        raise ConfigError(f"{name}: must be symmetric, got {_fmt(K)}")
    if psd:
        scale = max(1.0, float(np.max(np.abs(K))))  # eigenvalues of K / scale: no overflow for huge entries
        lo = scale * float(np.min(np.linalg.eigvalsh(0.5 * (K / scale + K.T / scale))))
        if lo < -1e-9 * scale:
            raise ConfigError(f"{name}: must be positive semi-definite (smallest eigenvalue {lo:.6g}), got {_fmt(K)}")
    return K


def check_positive_definite(name: str, K, size: int) -> np.ndarray:
    """A symmetric positive definite size x size matrix."""
    K = check_stiffness(name, K, psd=True, size=size)
    if float(np.min(np.linalg.eigvalsh(K))) <= 0:
        raise ConfigError(f"{name}: must be positive definite, got {_fmt(K)}")
    return K


def suggest(value: str, known, label: str = "known") -> str:
    """`` (did you mean 'x'?)`` for a near match among ``known``, else `` (label: a, b, c)``."""
    known = [str(k) for k in known]
    near = difflib.get_close_matches(str(value), known, n=1)
    return f" (did you mean {near[0]!r}?)" if near else f" ({label}: {', '.join(known)})"


def check_choice(name: str, value, choices, what: str = "") -> None:
    """``value`` is one of ``choices``; else ``name: unknown <what> 'v' (did you mean ...)``."""
    if value not in choices:
        if what:
            raise ConfigError(f"{name}: unknown {what} {value!r}{suggest(value, choices, what + 's')}")
        raise ConfigError(f"{name}: must be one of {', '.join(map(str, choices))}, got {value!r}")


@contextlib.contextmanager
def within(prefix: str):
    """Prefix the field path of a ``ConfigError`` raised inside the block.

    A config's ``validate()`` names its own fields (``port: ...``); its owner
    validates it ``within("robot")`` so the message reads ``robot.port: ...``
    (``within("walls[1]")``: ``walls[1].name: ...``).
    """
    try:
        yield
    except ConfigError as e:
        raise ConfigError(f"{prefix}.{e}" if prefix else str(e)) from None
