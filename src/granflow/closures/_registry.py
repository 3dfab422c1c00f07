"""Registry of closures by (kind, name).

A closure is registered with the frozen parameter dataclass it takes, so a solver, the case
loader and the common tests can build default parameters for any registered model::

    @register("frictional", "schaeffer", SchaefferParams)
    def schaeffer(eps_s, theta, div_v, strain_sq, params): ...

``get(kind, name)`` returns the function; an unknown kind or name raises a ``KeyError`` whose
message lists what is available.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

KINDS = ("radial", "kinetic", "frictional", "wall")


@dataclass(frozen=True)
class Entry:
    """One registered closure: the function and its parameter class."""

    kind: str
    name: str
    func: Callable
    params: type | None


_REGISTRY: dict[str, dict[str, Entry]] = {kind: {} for kind in KINDS}


def _check_kind(kind: str) -> dict[str, Entry]:
    if kind not in _REGISTRY:
        raise KeyError(f"unknown closure kind {kind!r}; allowed: {', '.join(KINDS)}")
    return _REGISTRY[kind]


def register(kind: str, name: str, params: type | None = None) -> Callable[[Callable], Callable]:
    """Decorator: register ``func`` as closure ``name`` of ``kind`` taking ``params``."""
    table = _check_kind(kind)

    def decorator(func: Callable) -> Callable:
        if name in table:
            raise ValueError(f"closure {kind}/{name} is registered twice")
        table[name] = Entry(kind, name, func, params)
        func.closure_kind = kind
        func.closure_name = name
        func.params_class = params
        return func

    return decorator


def entry(kind: str, name: str) -> Entry:
    """The registry entry (function and parameter class) of closure ``name`` of ``kind``."""
    table = _check_kind(kind)
    try:
        return table[name]
    except KeyError:
        raise KeyError(
            f"unknown {kind} closure {name!r}; available: {', '.join(sorted(table)) or '(none)'}"
        ) from None


def get(kind: str, name: str) -> Callable:
    """The closure function registered as ``name`` of ``kind``."""
    return entry(kind, name).func


def available(kind: str) -> tuple[str, ...]:
    """Names registered for ``kind``, sorted."""
    return tuple(sorted(_check_kind(kind)))
