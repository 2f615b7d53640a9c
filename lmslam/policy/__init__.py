"""Marker deployment policies, and a registry that makes them by name (the CLI's ``--policy NAME``).

A registry entry is a factory called with the keyword options of ``make_policy``: either a callable or a
``"module:attribute"`` string imported on first use, so policies with heavy dependencies cost nothing
until asked for. Add your own with ``register_policy(name, factory)``, or name the factory by its import
spec instead of a registered name (``make_policy("mypkg.policies:MyPolicy")``, ``--policy
mypkg.policies:MyPolicy``): worker processes find it by themselves (`lmslam.plugins`). A policy's parameters
(its ``params`` dataclass) change with `with_params`, on the command line ``--set policy.KEY=VALUE``.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from lmslam.config import from_dict, set_dotted, to_dict
from lmslam.errors import ConfigError
from lmslam.plugins import class_spec, guarded, in_worker_hint, is_spec, is_user_code, load
from lmslam.sim.interfaces import Policy, check_policy

PolicyFactory = Callable[..., Policy] | str

#: Policy name -> factory.
POLICIES: dict[str, PolicyFactory] = {
    "never": "lmslam.policy.baselines:NeverPolicy",
    "always": "lmslam.policy.baselines:AlwaysPolicy",
    "random": "lmslam.policy.baselines:RandomPolicy",
    "equidistant": "lmslam.policy.baselines:EquidistantPolicy",
    "density": "lmslam.policy.density:density_policy",
    "uncertainty": "lmslam.policy.uncertainty:UncertaintyPolicy",
    "doorway": "lmslam.policy.place:PlacePolicy",
}


def register_policy(name: str, factory: PolicyFactory, *, replace: bool = False) -> None:
    """Make ``make_policy(name, ...)`` call ``factory``; refuses to shadow a registered name (a built-in
    baseline, say) unless ``replace``, as ``lmslam.association.register`` does."""
    if not isinstance(name, str) or not name or is_spec(name) or name.endswith(".json"):
        raise ValueError(f"name must be a non-empty string without ':' (import specs) and not ending in "
                         f"'.json' (policy files), got {name!r}")
    if not (callable(factory) or (isinstance(factory, str) and is_spec(factory))):
        raise ValueError(f"factory must be callable or a 'package.module:attribute' string, got {factory!r}")
    if name in POLICIES and not replace:
        raise ValueError(f"policy {name!r} is already registered (pass replace=True to override)")
    POLICIES[name] = factory


def policy_names() -> list[str]:
    """The registered policy names, sorted."""
    return sorted(POLICIES)


def make_policy(name: str, **options: Any) -> Policy:
    """A new policy of registered ``name`` (or of the factory an import spec names), built with ``options``,
    or the learned one a ``policy.json`` file holds (`SoftmaxPolicy.load`); an unknown name or option is a
    ConfigError naming the key ``policy``."""
    is_file = name.endswith(".json") or Path(name).exists()  # a folder is told where its policy.json is
    if name not in POLICIES and not is_spec(name) and not options and is_file:
        from lmslam.policy.tabular import SoftmaxPolicy

        return SoftmaxPolicy.load(name)
    factory = POLICIES.get(name, name if is_spec(name) else None)
    if factory is None:
        raise ConfigError(
            "policy",
            f"unknown policy {name!r} (known: {', '.join(policy_names())}, package.module:attribute, or "
            f"PATH/policy.json){in_worker_hint()}",
        )
    if isinstance(factory, str):
        factory = load(factory, "policy")
    if not callable(factory):
        raise ConfigError("policy", f"{name}: {factory!r} is not callable")
    try:
        policy = guarded(factory, "policy", f"policy {name!r}")(**options)
    except TypeError as err:  # the options do not fit a built-in factory (user code says so itself)
        raise ConfigError("policy", f"{name}: {err}") from None
    check_policy(policy, f"policy {name!r}")
    return policy


def with_params(policy: Policy, changes: Mapping[str, Any]) -> Policy:
    """``policy`` rebuilt with its parameters (``policy.params``, a config dataclass, passed first to its
    constructor, as every built-in heuristic has it) changed by ``changes`` (``{"min_gap_m": 3.0}``): what
    ``--set policy.KEY=VALUE`` asks. A policy with a ``with_params(changes)`` method of its own (the learned
    one: ``tau``, ``prior_drop``) does it itself. A key it does not have, a bad value, or a policy without
    such parameters is one ConfigError naming ``policy.KEY``."""
    if not changes:
        return policy
    own = getattr(policy, "with_params", None)
    if callable(own):
        return own(changes)
    params = getattr(policy, "params", None)
    if not dataclasses.is_dataclass(params) or isinstance(params, type):
        raise ConfigError(
            f"policy.{next(iter(changes))}", f"{policy.name} has no parameters to set ({len(changes)} given)"
        )
    data = to_dict(params)
    for key, value in changes.items():
        set_dotted(data, key, value)
    try:
        return type(policy)(from_dict(type(params), data, prefix="policy"))  # type: ignore[call-arg]
    except ConfigError as err:  # a parameter's own check names it under its class ("place.min_gap_m")
        raise ConfigError(f"policy.{err.key.rsplit('.', 1)[-1]}", err.why) from None


def policy_identity(policy: Policy) -> Any:
    """What decides a policy's behaviour, as plain data (what fingerprints of its runs hash): its table
    (learned), its parameters (heuristics) or just its name (baselines); a policy of one's own also by its
    class's spec, whose file's digest the fingerprint then holds (two classes may share a name)."""
    if hasattr(policy, "to_json"):
        ident = policy.to_json()
    else:
        params = getattr(policy, "params", None)
        plain = to_dict(params) if dataclasses.is_dataclass(params) else params
        ident = {"name": policy.name, "params": plain}
    return {"class": class_spec(policy), "policy": ident} if is_user_code(policy) else ident
