"""Data association for range-bearing landmark SLAM, pure numpy (no gtsam).

Every method has one signature, ``method(z, z_hat, C, R, confidence=0.95) -> (m,) int array`` (see
`nearest_neighbour`), so the SLAM front end picks one by name (`method`): from `METHODS`, where users add
their own with `register`, or by an import spec ``"package.module:function"``, which worker processes
resolve by themselves (a name registered at run time exists only in the process that registered it).
"""

from __future__ import annotations

import inspect
from collections.abc import Callable

from lmslam.association.gating import IntArray
from lmslam.association.jcbb import jcbb
from lmslam.association.nearest_neighbour import nearest_neighbour
from lmslam.errors import ConfigError
from lmslam.plugins import in_worker_hint, is_spec, load

AssociationMethod = Callable[..., IntArray]

METHODS: dict[str, AssociationMethod] = {"nn": nearest_neighbour, "jcbb": jcbb}


def register(name: str, fn: AssociationMethod, *, replace: bool = False) -> None:
    """Make `fn` available as METHODS[name]; refuses to shadow an existing name unless `replace`."""
    if not isinstance(name, str) or not name or name == "gt" or is_spec(name):
        raise ValueError(f"name must be a non-empty string other than 'gt' (the true ids) and without ':' "
                         f"(import specs), got {name!r}")
    if not callable(fn):
        raise ValueError(f"fn must be callable, got {fn!r}")
    if not _takes_the_arguments(fn):
        raise ValueError(f"fn must take (z, z_hat, C, R, confidence), got {fn!r}")
    if name in METHODS and not replace:
        raise ValueError(f"name {name!r} is already registered (pass replace=True to override)")
    METHODS[name] = fn


def method(name: str, key: str = "association") -> AssociationMethod | None:
    """The method ``name`` selects: None for ``"gt"`` (the true ids), a registered method, or the function an
    import spec names; anything else is a ConfigError naming the config key ``key``."""
    if name == "gt":
        return None
    if name in METHODS:
        return METHODS[name]
    if not is_spec(name):
        known = ", ".join(["gt", *METHODS])
        raise ConfigError(
            key, f"unknown method {name!r} (known: {known}, or package.module:function){in_worker_hint()}"
        )
    fn = load(name, key)
    if not callable(fn):
        raise ConfigError(key, f"{name!r} is not callable")
    if not _takes_the_arguments(fn):
        raise ConfigError(key, f"{name!r} cannot be called as method(z, z_hat, C, R, confidence)")
    return fn


def _takes_the_arguments(fn: AssociationMethod) -> bool:
    """Whether ``fn`` accepts the front end's call (False only when its signature says it cannot)."""
    try:
        signature = inspect.signature(fn)
    except (TypeError, ValueError):  # a builtin without one: the call will tell
        return True
    try:
        signature.bind(None, None, None, None, 0.95)
    except TypeError:
        return False
    return True


__all__ = ["METHODS", "AssociationMethod", "jcbb", "method", "nearest_neighbour", "register"]
