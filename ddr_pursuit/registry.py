"""Open registries: a name -> ``"module:attribute"`` table, extended by entry points.

The shape is python-can's ``can.interface`` registry: the built-in choices are strings, imported
only when chosen (the CAN path never loads pymavlink, a robot run never loads the simulator), and
another package adds a choice without a fork by declaring an entry point in *its* pyproject::

    [project.entry-points."ddr_pursuit.drives"]
    mydrive = "my_package.drive:MyDrive"

Each registry is the single source of its choices (CLI choices, robot-file schema, docs). A name
that a package registers twice, or that clashes with a built-in, keeps the built-in (first wins)
and the clash is reported by :meth:`Registry.clashes`.
"""
from __future__ import annotations

import importlib
import logging
from collections.abc import Iterable, Iterator
from importlib import metadata
from typing import Any

from ddr_pursuit.controller.errors import ParameterError

__all__ = ["Registry", "load_target"]

_log = logging.getLogger(__name__)


def load_target(target: str) -> Any:
    """The object a ``"package.module:attribute"`` string names (a module for ``"package.module"``)."""
    module, _, attr = target.partition(":")
    obj: Any = importlib.import_module(module)
    for part in attr.split(".") if attr else ():
        obj = getattr(obj, part)
    return obj


class Registry:
    """Choices of one kind: ``builtin`` (name -> target string) plus the entry points of ``group``.

    Parameters
    ----------
    group : str
        The entry-point group (``ddr_pursuit.drives``, ``ddr_pursuit.transports``,
        ``ddr_pursuit.targets``, ``ddr_pursuit.evaders``, ``ddr_pursuit.commands``, ...).
    builtin : dict[str, str]
        The project's own choices, name -> ``"module:attribute"``, in display order.
    what : str
        What one choice is, for error messages (``"drive"``).
    """

    def __init__(self, group: str, builtin: dict[str, str], *, what: str) -> None:
        self.group, self.what = group, what
        self._builtin = dict(builtin)
        self._extra: dict[str, str] | None = None  # the entry points, read once on first use
        self._clashes: list[str] = []
        self._loaded: dict[str, Any] = {}

    def _plugins(self) -> dict[str, str]:
        if self._extra is None:
            extra: dict[str, str] = {}
            found: Iterable[metadata.EntryPoint]
            try:
                found = metadata.entry_points(group=self.group)
            except Exception:  # a broken distribution's metadata must not end a run
                found = ()
            for ep in found:
                if ep.name in self._builtin or ep.name in extra:
                    dist = getattr(getattr(ep, "dist", None), "name", None) or "?"
                    clash = f"{self.group}: {ep.name!r} = {ep.value} (from {dist}) ignored: the name is taken"
                    self._clashes.append(clash)
                    _log.warning("%s", clash)  # once per registry and process: the entry points are read once
                    continue
                extra[ep.name] = ep.value
            self._extra = extra
        return self._extra

    def add(self, name: str, target: Any) -> None:
        """Register ``name`` -> ``target`` at run time (a test, or code that cannot declare an entry point).

        ``target`` is a ``"module:attribute"`` string, or the object itself."""
        if name in self.targets():
            raise ParameterError(f"{self.what} {name!r} is registered already")
        if isinstance(target, str):
            self._plugins()[name] = target
        else:
            self._plugins()[name] = f"{getattr(target, '__module__', '?')}:{getattr(target, '__qualname__', '?')}"
            self._loaded[name] = target

    def remove(self, name: str) -> None:
        """Undo :meth:`add` (built-ins stay)."""
        self._plugins().pop(name, None)
        self._loaded.pop(name, None)

    def targets(self) -> dict[str, str]:
        """Every choice, name -> target string: the built-ins first, then the plug-ins."""
        return {**self._builtin, **self._plugins()}

    def names(self) -> tuple[str, ...]:
        """The choices' names (built-ins first)."""
        return tuple(self.targets())

    def builtin(self) -> tuple[str, ...]:
        """The project's own choices' names."""
        return tuple(self._builtin)

    def clashes(self) -> list[str]:
        """Entry points that were ignored because the name was taken."""
        self._plugins()
        return list(self._clashes)

    def __contains__(self, name: object) -> bool:
        return isinstance(name, str) and name in self.targets()

    # a read-mostly mapping: ``tuple(REG)``, ``REG[name]`` (the loaded object), ``REG[name] = obj`` (add)
    def __iter__(self) -> Iterator[str]:
        return iter(self.names())

    def __len__(self) -> int:
        return len(self.targets())

    def __getitem__(self, name: str) -> Any:
        return self.load(name)

    def __setitem__(self, name: str, obj: Any) -> None:
        self.add(name, obj)

    def __delitem__(self, name: str) -> None:
        self.remove(name)

    def target(self, name: str) -> str:
        """The target string of ``name``; ParameterError listing the choices for an unknown one."""
        try:
            return self.targets()[name]
        except KeyError:
            raise ParameterError(f"{self.what}={name!r}: one of {', '.join(self.names())}") from None

    def load(self, name: str) -> Any:
        """The object registered as ``name``, imported on first use; a plug-in that fails to import is a
        ParameterError naming it (a domain error, as python-can's ``CanInterfaceNotImplementedError``)."""
        if name not in self._loaded:
            target = self.target(name)
            try:
                self._loaded[name] = load_target(target)
            except Exception as e:  # whatever a plug-in raises on import: one line naming it, never a traceback
                why = " ".join(f"{type(e).__name__}: {e}".split())  # one line, whatever the message holds
                raise ParameterError(f"{self.what} {name!r} ({target}) cannot be loaded: {why}") from None
        return self._loaded[name]
