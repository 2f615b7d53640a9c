"""User code named by an import spec, ``"package.module:attribute"``.

A policy or association method registered at run time (``register_policy``, ``association.register``) exists
only in the process that registered it: the learner's and the experiments' process pools start their
workers from a fresh interpreter (forkserver), and a Dask worker runs on another machine. An import spec
travels in the config as text and every process resolves it by importing the module, so user code works
with any number of workers, as long as the module is importable where the workers run.
"""

from __future__ import annotations

import functools
import hashlib
import importlib
import os
import re
import sys
import traceback
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from lmslam.errors import ConfigError, LmslamError


def is_spec(name: str) -> bool:
    """Whether ``name`` is an import spec rather than a registered name (registered names have no colon)."""
    return ":" in name


def in_worker_hint() -> str:
    """What an unknown name's error adds in a worker process, where the cause is most likely a name
    registered in the parent (module docstring): empty in the process that reads the config."""
    import multiprocessing

    if multiprocessing.parent_process() is None:
        return ""
    return ("; in a worker process, which knows only the names registered where it starts: name your own by "
            "its import spec instead of register()")


def short_name(spec: str) -> str:
    """The last name of a spec's attribute (``FarPolicy`` of ``"mypkg.policies:FarPolicy"``): what tables
    call user code, as short as the toolkit's own names; the journal keeps the whole spec."""
    return spec.partition(":")[2].rpartition(".")[2]


def load(spec: str, key: str) -> Any:
    """The object ``spec`` names (``"package.module:attribute"``, the attribute may be dotted); a spec that
    does not import is a ConfigError naming the config key ``key``."""
    module, _, attr = spec.partition(":")
    if not module or not attr:
        raise ConfigError(key, f"{spec!r} is not an import spec 'package.module:attribute'")
    _import_from_here()
    try:
        obj: Any = importlib.import_module(module)
    except Exception as err:  # a user module may fail in any way while it imports
        why = f"cannot import {module!r} ({type(err).__name__}: {err}){_import_raised_at(err)}"
        raise ConfigError(key, why) from None
    for part in attr.split("."):
        try:
            obj = getattr(obj, part)
        except AttributeError:
            raise ConfigError(key, f"module {module!r} has no attribute {attr!r}") from None
    return obj


_SPEC = re.compile(r"[A-Za-z_]\w*(\.[A-Za-z_]\w*)*:[A-Za-z_]\w*(\.[A-Za-z_]\w*)*")


def code_digests(data: Any) -> dict[str, str]:
    """Per import spec of user code anywhere in plain ``data`` (an association method or approach of a
    config, a policy's class), a digest of the source file that defines it. Fingerprints hold them, so an
    edit of that file computes its runs anew instead of reusing the old code's (the toolkit's own changes
    have `NUMBERS_REVISION`); a file it imports from is not followed. Text that does not import is none."""
    found = {}
    for text in _strings(data):
        if _SPEC.fullmatch(text) and (digest := _spec_digest(text)):
            found[text] = digest
    return found


def _strings(data: Any) -> Iterator[str]:
    if isinstance(data, str):
        yield data
    elif isinstance(data, dict):
        for value in data.values():
            yield from _strings(value)
    elif isinstance(data, list):
        for value in data:
            yield from _strings(value)


def _spec_digest(spec: str) -> str | None:
    try:
        obj = load(spec, "")
    except ConfigError:
        return None
    path = getattr(sys.modules.get(getattr(obj, "__module__", None) or ""), "__file__", None)
    if not is_user_code(obj) or not path:
        return None
    stat = os.stat(path)
    return _file_digest(path, stat.st_mtime_ns, stat.st_size)


@functools.cache
def _file_digest(path: str, mtime_ns: int, size: int) -> str:
    """The digest of a file's bytes, read again only when its time stamp or size changes."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()[:16]


def _import_from_here() -> None:
    """Let a spec name a package in the current folder. ``python -m`` puts that folder on the import path,
    the ``lmslam`` command does not; it is appended, so it shadows nothing installed. The worker processes,
    started later, inherit the path."""
    here = os.getcwd()
    if here not in sys.path and "" not in sys.path:
        sys.path.append(here)


def class_spec(obj: object) -> str:
    """The import spec of ``obj``'s class, ``package.module:Class``: what ``--policy`` names it by."""
    return f"{type(obj).__module__}:{type(obj).__qualname__}"


def is_user_code(obj: object) -> bool:
    """Whether ``obj`` (a function, a class or an instance of one) is defined outside the toolkit."""
    module = getattr(obj, "__module__", None) or ""
    return module != "lmslam" and not module.startswith("lmslam.")


@contextmanager
def user_code(
    key: str, what: str, code: object, passes: tuple[type[BaseException], ...] = ()
) -> Iterator[None]:
    """Within the block, an exception that ``code`` (a plugin: a policy, an association method) raises is
    one ConfigError naming the config ``key`` and ``what`` raised it: a bug of the user's, to be told in one
    line, not a traceback and not a failed episode. The toolkit's own errors, the exceptions of its own
    code (its bugs, with their tracebacks) and those of the kinds ``passes`` names (a numerical breakdown
    the caller counts as a failed episode, also where a plugin calls the toolkit) pass, the last saying
    where in the plugin it was met: a bug of its own looks like the estimate's breakdown otherwise."""
    try:
        yield
    except LmslamError:
        raise
    except passes as err:
        at = _raised_at(err, code)
        try:
            told = type(err)(f"{what} raised {type(err).__name__}: {err}{at}")
        except Exception:  # a kind whose constructor takes other arguments: as it was raised
            told = err
        if not at or told is err:
            raise
        raise told from err
    except Exception as err:
        if not is_user_code(code):
            raise
        raise ConfigError(key, f"{what} raised {type(err).__name__}: {err}{_raised_at(err, code)}") from err


def _import_raised_at(err: BaseException) -> str:
    """`` (at FILE:LINE)``: the last line of a module's own code that the error of its import passed through
    (an import of a missing package in it, say); nothing where only the import machinery did (a misspelt
    module name)."""
    machinery = (os.path.realpath(__file__), os.path.dirname(os.path.realpath(importlib.__file__)) + os.sep)
    lines = [f for f in traceback.extract_tb(err.__traceback__)
             if not f.filename.startswith("<") and not os.path.realpath(f.filename).startswith(machinery)]
    return f" (at {_shown(lines[-1].filename)}:{lines[-1].lineno})" if lines else ""


def _shown(path: str) -> str:
    """``path`` relative to the current folder where it lies below it (as a user would type it)."""
    path = os.path.realpath(path)
    return os.path.relpath(path) if path.startswith(os.getcwd() + os.sep) else path


def _raised_at(err: BaseException, code: object) -> str:
    """`` (at FILE:LINE)``: the last line of ``code``'s own module that ``err`` passed through, so that the
    one-line error, which shows no traceback, names where to look in the plugin; else nothing."""
    module = sys.modules.get(getattr(code, "__module__", None) or "")
    source = getattr(module, "__file__", None)
    if source is None:
        return ""
    source = os.path.realpath(source)
    lines = [f for f in traceback.extract_tb(err.__traceback__) if os.path.realpath(f.filename) == source]
    if not lines:
        return ""
    return f" (at {_shown(source)}:{lines[-1].lineno})"


def guarded(
    fn: Callable[..., Any], key: str, what: str, code: object = None,
    passes: tuple[type[BaseException], ...] = (),
) -> Callable[..., Any]:
    """``fn`` calling under `user_code` when ``code`` (default ``fn``) is a plugin, else ``fn`` itself: the
    toolkit's own policies and methods, on the episode loop, pay nothing for it."""
    if not is_user_code(fn if code is None else code):
        return fn

    def call(*args: Any, **kwargs: Any) -> Any:
        with user_code(key, what, fn if code is None else code, passes):
            return fn(*args, **kwargs)

    return call


def brief(value: object, first: int = 6) -> str:
    """``value``, a plugin's answer, in one short line for an error message: an array as its ``first``
    entries, its shape and dtype (numpy would print all of it, over many lines)."""
    import numpy as np

    if isinstance(value, np.ndarray):
        flat = value.ravel()
        shown = " ".join(str(v) for v in flat[:first].tolist()) + (" ..." if flat.size > first else "")
        return f"[{shown}] (shape {value.shape}, {value.dtype})"
    text = " ".join(repr(value).split())
    return text if len(text) <= 60 else f"{text[:57]}..."
