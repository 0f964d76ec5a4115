"""The table of control laws by name: :func:`register`, and entry points.

A package adds a law by declaring an entry point in the group
``robosquad.controllers`` (name = law name, value = ``module:Class``); the entry
points are loaded the first time a law is looked up that is not registered yet.
robosquad's own laws are declared so too (``pyproject.toml``), and
:mod:`robosquad.controllers` registers them when it is imported: the engine finds
a law by its name here and never imports one.
"""

from __future__ import annotations

from importlib.metadata import entry_points

from .contract import PERCEPTS, Controller, ControllerError

ENTRY_POINT_GROUP = "robosquad.controllers"
_LAWS: dict[str, type[Controller]] = {}
#: entry points that failed to load: law name -> why
_BROKEN: dict[str, str] = {}
_entry_points_loaded = False


def register(name: str, cls: type[Controller], *, replace: bool = False) -> type[Controller]:
    """Make ``cls`` available as law ``name`` (scenario: ``controller.law: name``)."""
    if not isinstance(name, str) or not name:
        raise ValueError("a law's name must be a non-empty string")
    for attr in ("needs", "communication", "init_memory", "command"):
        if not hasattr(cls, attr):
            raise TypeError(f"law {name!r}: {cls.__name__} has no {attr!r} (see "
                            "robosquad.law.Controller)")
    bad = set(cls.needs) - PERCEPTS
    if bad:
        raise TypeError(f"law {name!r}: unknown percepts {sorted(bad)}; "
                        f"expected some of {sorted(PERCEPTS)}")
    if cls.communication not in ("none", "optional", "required"):
        raise TypeError(f"law {name!r}: communication must be 'none', 'optional' or "
                        f"'required', not {cls.communication!r}")
    if name in _LAWS and _LAWS[name] is not cls and not replace:
        raise ValueError(f"law {name!r} is already registered ({_LAWS[name].__name__}); "
                         "pass replace=True to override it")
    _LAWS[name] = cls
    _BROKEN.pop(name, None)
    return cls


def unregister(name: str) -> None:
    """Forget law ``name`` (nothing happens if it is not registered)."""
    _LAWS.pop(name, None)
    _BROKEN.pop(name, None)


def _load_entry_points() -> None:
    """Register the laws other packages declare. A plug-in that fails to load does not
    break the others: the failure is reported when its law is asked for."""
    global _entry_points_loaded
    if _entry_points_loaded:
        return
    _entry_points_loaded = True
    for ep in entry_points(group=ENTRY_POINT_GROUP):
        if ep.name in _LAWS:
            continue
        try:
            register(ep.name, ep.load())
        except Exception as exc:  # noqa: BLE001 - a third-party package's import error
            _BROKEN[ep.name] = (f"the entry point {ep.name} = {ep.value!r} (group "
                                f"{ENTRY_POINT_GROUP!r}) failed to load: "
                                f"{type(exc).__name__}: {exc}")


def available() -> list[str]:
    """Names of the registered laws, sorted."""
    _load_entry_points()
    return sorted(_LAWS)


def get(name: str, field_path: str = "controller.law") -> type[Controller]:
    """The class registered as ``name``; a :class:`ControllerError` naming the field if none."""
    if name not in _LAWS:
        _load_entry_points()
    try:
        return _LAWS[name]
    except KeyError:
        import difflib

        if name in _BROKEN:
            raise ControllerError(field_path, _BROKEN[name]) from None
        close = difflib.get_close_matches(name, list(_LAWS), n=1)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        raise ControllerError(
            field_path, f"unknown law {name!r}{hint}; registered: {', '.join(available())}"
        ) from None
