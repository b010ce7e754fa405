"""Backends: where concrete schemata find the code that executes them.

A backend is anything that lists primitives by name — a dict of callables, a
module or object with decorated functions or a ``primitives`` attribute, or a
list of callables — and may also be a *sensor* (a ``sense(executive)`` callable
that writes the world on its own schedule) or give the clock. This module sits
below the executive: what a primitive reaches of the executive is the
:class:`Host` protocol, so it never imports :mod:`htnexec.executive`.
"""

from __future__ import annotations

import importlib
import inspect
import os
import sys
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any, Protocol

from .errors import BackendError

if TYPE_CHECKING:
    import random

    from .clock import Clock
    from .tree import Node, Tree
    from .world import World

__all__ = [
    "Backend", "Context", "Host", "PrimitiveSpec", "load_backend", "primitive", "resolve_backends",
    "signature_problem",
]

ENTRY_POINT_GROUP = "htnexec.backends"


@dataclass(frozen=True, slots=True)
class PrimitiveSpec:
    """A primitive and how the executive must treat it."""

    name: str
    fn: Callable[..., Any]
    resources: tuple[str, ...] = ()
    retries: int | None = None
    preemptible: bool = True
    on_cancel: Callable[[Context], Any] | None = None
    backend: str = "?"
    kind: str = field(default="function")  # function | generator | async
    timeout: float | None = None
    """Seconds after which a running attempt is cancelled and counts as failed: clock
    seconds, except for a coroutine under a simulated clock, which runs in wall seconds."""

    @staticmethod
    def kind_of(fn: Callable[..., Any]) -> str:
        if inspect.isgeneratorfunction(fn):
            return "generator"
        if inspect.iscoroutinefunction(fn):
            return "async"
        return "function"


def primitive(
    fn: Callable[..., Any] | None = None,
    *,
    name: str | None = None,
    resources: Iterable[str] = (),
    retries: int | None = None,
    preemptible: bool = True,
    on_cancel: Callable[[Context], Any] | None = None,
    timeout: float | None = None,
) -> Any:
    """Attach executive metadata to a primitive function.

    >>> @primitive(resources=("arm",), retries=1)
    ... def kr60_pick(ctx): ...
    >>> kr60_pick.__htnexec_primitive__.resources
    ('arm',)
    """

    def mark(f: Callable[..., Any]) -> Callable[..., Any]:
        res = (resources,) if isinstance(resources, str) else tuple(resources)
        if retries is not None and (not isinstance(retries, int) or retries < 0):
            raise BackendError(f"primitive {name or f.__name__}: retries must be an int >= 0")
        if timeout is not None and not (isinstance(timeout, int | float) and timeout > 0):
            raise BackendError(
                f"primitive {name or f.__name__}: timeout must be a number of seconds > 0")
        f.__htnexec_primitive__ = PrimitiveSpec(  # type: ignore[attr-defined]
            name or f.__name__, f, res, retries, preemptible, on_cancel,
            kind=PrimitiveSpec.kind_of(f), timeout=timeout,
        )
        return f

    return mark(fn) if fn is not None else mark


class Host(Protocol):
    """What primitives and sensors use of the :class:`~htnexec.executive.Executive`.

    A protocol, so that backends need not import the executive that imports them.
    """

    world: World
    clock: Clock
    random: random.Random

    def allocate(self, task: str, *args: object) -> Tree:
        """Allocate ``task`` (or the task named so, with ``args``) as a new live tree."""
        ...


class Context:
    """What a primitive sees: its grounded arguments, the world, the executive."""

    __slots__ = ("_cancelled", "args", "attempt", "executive", "node", "spec", "world")

    def __init__(self, executive: Host, node: Node, spec: PrimitiveSpec, attempt: int):
        self.executive = executive
        self.world: World = executive.world
        self.node = node
        self.args: tuple[Any, ...] = node.vals
        self.spec = spec
        self.attempt = attempt
        self._cancelled = False

    @property
    def name(self) -> str:
        return self.spec.name

    @property
    def path(self) -> str:
        return self.node.path

    @property
    def now(self) -> float:
        return self.executive.clock.now()

    @property
    def random(self) -> random.Random:
        """The executive's seeded generator: use it for every random choice."""
        return self.executive.random

    @property
    def cancelled(self) -> bool:
        return self._cancelled

    def __repr__(self) -> str:
        return f"<Context {self.node.call} attempt {self.attempt}>"


class Backend:
    """Primitives gathered from one source, by name, plus optional sensor and clock."""

    def __init__(self, label: str, source: Any) -> None:
        self.label = label
        self.source = source
        self.primitives: dict[str, PrimitiveSpec] = {}
        self.sensor: Callable[[Host], Any] | None = None  # called with the executive
        self.clock: Any = None
        self.provide: Callable[[str], Any] | None = None
        self._gather(source)

    def lookup(self, name: str) -> PrimitiveSpec | None:
        """The primitive called ``name``, asking ``provide(name)`` for names not listed."""
        spec = self.primitives.get(name)
        if spec is None and self.provide is not None:
            made = self.provide(name)
            if made is not None:
                self._add(name, made)
                spec = self.primitives[name]
        return spec

    def _add(self, key: str | None, fn: Any) -> None:
        if isinstance(fn, PrimitiveSpec):
            spec = fn
        else:
            if not callable(fn):
                raise BackendError(
                    f"backend {self.label}: {key!r} is {type(fn).__name__}, not a callable"
                )
            meta: PrimitiveSpec | None = getattr(fn, "__htnexec_primitive__", None)
            if meta is None:
                name = key or getattr(fn, "__name__", None)
                if not name:
                    raise BackendError(f"backend {self.label}: cannot name primitive {fn!r}")
                spec = PrimitiveSpec(name, fn, kind=PrimitiveSpec.kind_of(fn))
            else:
                spec = meta
                if key and key != meta.name:
                    spec = replace(meta, name=key)
        spec = replace(spec, backend=self.label, kind=PrimitiveSpec.kind_of(spec.fn))
        _check_signature(spec, self.label)
        self.primitives[spec.name] = spec

    def _gather(self, src: Any) -> None:
        if isinstance(src, Mapping):
            for k, v in src.items():
                self._add(str(k), v)
            return
        if isinstance(src, list | tuple):
            for v in src:
                self._add(None, v)
            return
        listed = getattr(src, "primitives", None)
        if listed is not None and not callable(listed):
            self._gather(listed)
        elif callable(listed) and not inspect.isclass(src):
            self._gather(listed())
        # Decorated functions and bound methods found on a module or an object.
        for attr in dir(src):
            if attr.startswith("_"):
                continue
            try:
                value = getattr(src, attr)
            except Exception:  # properties that fail are not primitives
                continue
            meta = getattr(value, "__htnexec_primitive__", None)
            if meta is not None and meta.name not in self.primitives:
                spec = replace(meta, fn=value, backend=self.label)
                _check_signature(spec, self.label)
                self.primitives[meta.name] = spec
        sense = getattr(src, "sense", None)
        if callable(sense):
            self.sensor = sense
        self.clock = getattr(src, "clock", None)
        provide = getattr(src, "provide", None)
        self.provide = provide if callable(provide) else None
        if not self.primitives and self.sensor is None and self.provide is None:
            raise BackendError(
                f"backend {self.label} lists no primitives: give a dict of name → function, "
                "a module or object with @htnexec.primitive functions or a 'primitives' "
                "attribute, or a 'sense' method"
            )


def _where(fn: Callable[..., Any]) -> str:
    code = getattr(inspect.unwrap(fn), "__code__", None)
    return f" ({code.co_filename}:{code.co_firstlineno})" if code is not None else ""


def signature_problem(spec: PrimitiveSpec, error: BaseException | None = None) -> str:
    """What is wrong with a primitive that cannot be called as ``fn(ctx)``, and the fix."""
    fname = getattr(spec.fn, "__name__", None) or spec.name
    try:
        shown = f"{fname}{inspect.signature(spec.fn)}"
    except (TypeError, ValueError):
        shown = fname
    said = f": {error}" if error is not None else ""
    return (
        f"primitive {spec.name!r}{_where(spec.fn)} is {shown}, which cannot be "
        f"called with the context alone{said}; a primitive takes one argument, "
        f"def {spec.name}(ctx): ..., and reads the task's arguments from ctx.args"
    )


def _check_signature(spec: PrimitiveSpec, backend: str) -> None:
    try:
        sig = inspect.signature(spec.fn)
    except (TypeError, ValueError):
        return  # not introspectable (a builtin): a wrong call is caught when it happens
    try:
        sig.bind(None)
    except TypeError:
        raise BackendError(f"backend {backend}: {signature_problem(spec)}") from None


def load_backend(spec: str) -> Backend:
    """``module:attr``, a module name, or the name of an installed ``htnexec.backends`` plugin."""
    if ":" not in spec:
        plugin = _entry_point(spec)
        if plugin is not None:
            return Backend(spec, plugin)
    module_name, _, attr = spec.partition(":")
    if os.getcwd() not in sys.path and "" not in sys.path:
        sys.path.insert(0, os.getcwd())
    try:
        module = importlib.import_module(module_name)
    except ImportError as e:
        known = ", ".join(sorted(installed_backends())) or "none"
        raise BackendError(
            f"backend {spec!r}: cannot import module {module_name!r} ({e}); "
            f"write MODULE:OBJECT with MODULE importable from here; installed plugins: {known}"
        ) from None
    except Exception as e:
        raise BackendError(
            f"backend {spec!r}: importing {module_name!r} raised {type(e).__name__}: {e}"
        ) from None
    obj: Any = module
    for part in filter(None, attr.split(".")):
        try:
            obj = getattr(obj, part)
        except AttributeError:
            where = getattr(module, "__file__", None) or "a built-in module"
            raise BackendError(
                f"backend {spec!r}: module {module_name!r} has no attribute {part!r} "
                f"(the module imported is {where}; the current folder is searched first, "
                f"then the installed packages)"
            ) from None
    if inspect.isclass(obj):
        obj = _build(spec, obj)
    return Backend(spec, obj)


def _build(spec: str, cls: type) -> Any:
    """An instance of a backend class named on its own, which must need no arguments."""
    try:
        return cls()
    except TypeError as e:
        if not e.__traceback__ or e.__traceback__.tb_next is not None:
            raise BackendError(
                f"backend {spec!r}: {cls.__name__}() raised TypeError: {e}"
            ) from None
        raise BackendError(
            f"backend {spec!r}: {cls.__name__} needs arguments, and a backend named on the "
            f"command line is built with none ({e}); name an object, a module, or a function "
            f"or class that needs no arguments and returns the backend"
        ) from None
    except Exception as e:
        raise BackendError(f"backend {spec!r}: building {cls.__name__}() raised "
                           f"{type(e).__name__}: {e}") from None


def installed_backends() -> dict[str, Any]:
    from importlib.metadata import entry_points

    return {ep.name: ep for ep in entry_points(group=ENTRY_POINT_GROUP)}


def _entry_point(name: str) -> Any:
    ep = installed_backends().get(name)
    if ep is None:
        return None
    try:
        obj = ep.load()
    except Exception as e:
        raise BackendError(f"plugin backend {name!r} ({ep.value}) failed to load: {e}") from None
    return _build(f"{name} ({ep.value})", obj) if inspect.isclass(obj) else obj


def resolve_backends(backends: Iterable[Any]) -> list[Backend]:
    out: list[Backend] = []
    for i, b in enumerate(backends):
        if isinstance(b, Backend):
            out.append(b)
        elif isinstance(b, str):
            out.append(load_backend(b))
        else:
            label = getattr(b, "__name__", None) or type(b).__name__
            out.append(Backend(f"{label}#{i}" if label in ("dict", "list") else label, b))
    return out
