"""Bring your own controller: the plug-in protocol and how a run names a controller.

The protocol is two methods, one object per cylinder::

    reset(measured_m)                          # clear state at the measured rod position [m]
    __call__(reference_m, measured_m, dt_s)    # -> valve command u [V], a float

An object is made per cylinder by a *factory* ``factory(cylinder, params) -> controller``
(``cylinder`` is "AC" or "DE", ``params`` the run's :class:`rnmujoco.params.Params`), and a class
whose constructor takes those two arguments is such a factory. Optional class attributes:

- ``name``: the label in outputs (file names, records); default: the class or function name;
- ``output_limit_V``: the command limit the metrics count saturation against; default: the
  valve's full-current command, current limit / Ka;
- ``parameters``: ``{key: default}``, the values the controller reads from the parameters file's
  ``[plugins.<name>]`` table (:meth:`Params.plugin`);
- ``search_space``: ``{key: (low, high, "log" | "linear")}`` for ``rnmujoco tune``.

On the command line (``--controllers``/``--controller``) a plug-in is ``PATH.py:NAME`` or
``package.module:NAME``, beside the built-in names. The four built-in controllers stay on the
fully compiled path; a plug-in is called from Python once per control tick while MuJoCo and the
hydraulics stay compiled (:class:`rnmujoco.simulation.ClosedLoop`).
"""

from __future__ import annotations

import copy
import importlib
import importlib.util
import math
import sys
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from rnmujoco.control.controllers import CONTROLLERS
from rnmujoco.control.controllers.layout import BUILTIN_KINDS
from rnmujoco.errors import UserError, did_you_mean

__all__ = ["ControllerChoice", "resolve_controller", "resolve_controllers", "load_plugin",
           "is_controller_object", "BUILTIN_NAMES"]

# the built-in controllers, in the order every table lists them (defined by the registry)
BUILTIN_NAMES = tuple(CONTROLLERS)
SCALES = ("log", "linear")


def is_controller_object(obj: Any) -> bool:
    """True for an object that follows the protocol (not a class or a plain function)."""
    return (not isinstance(obj, type) and callable(getattr(obj, "reset", None))
            and callable(obj) and hasattr(type(obj), "__call__")
            and not _is_function(obj))


def _is_function(obj: Any) -> bool:
    import types
    return isinstance(obj, (types.FunctionType, types.BuiltinFunctionType, types.MethodType))


@dataclass(frozen=True)
class ControllerChoice:
    """One controller of a run: a built-in name, or a plug-in made per cylinder by ``factory``.

    ``spec`` is what the command line gave (``pid``, ``examples/sliding_mode.py:SlidingMode``),
    enough to make it again in another process (Dask workers); None for an object or factory
    handed over from Python."""

    label: str
    builtin: str | None = None
    factory: Callable[[str, Any], Any] | None = field(default=None, compare=False)
    spec: str | None = None

    @property
    def compiled(self) -> bool:
        return self.builtin is not None

    @property
    def search_space(self) -> dict[str, tuple[float, float, str]]:
        """The plug-in's declared tuning space, checked (empty if it declares none)."""
        if self.builtin is not None:
            raise UserError("built-in controllers take their search space from "
                            "rnmujoco.tuning.search_space")
        space = getattr(self.factory, "search_space", None) or {}
        checked = {}
        for key, bounds in space.items():
            try:
                lo, hi, scale = bounds
                lo, hi = float(lo), float(hi)
            except (TypeError, ValueError):
                raise UserError(f"controller {self.label!r}: search_space[{key!r}] = {bounds!r} "
                                "is not allowed; allowed: (low, high, 'log' or 'linear')") from None
            if scale not in SCALES or not (math.isfinite(lo) and math.isfinite(hi) and lo < hi) \
                    or (scale == "log" and lo <= 0):
                raise UserError(f"controller {self.label!r}: search_space[{key!r}] = {bounds!r} "
                                "is not allowed; allowed: finite low < high (low > 0 for 'log'), "
                                "scale 'log' or 'linear'")
            checked[key] = (lo, hi, scale)
        return checked

    @property
    def parameters(self) -> dict[str, float]:
        """The plug-in's parameter defaults (``[plugins.<label>]`` keys)."""
        if self.builtin is not None:
            return {}
        return dict(getattr(self.factory, "parameters", None) or {})

    def make(self, cylinder: str, params, plant: str = "arm"):
        """A fresh controller for ``cylinder`` on ``plant`` ("arm" or "bench")."""
        if self.builtin is not None:
            from rnmujoco.control.controllers import make_controller
            return make_controller(self.builtin, params, plant)
        try:
            ctl = self.factory(cylinder, params)
        except UserError:
            raise
        except Exception as exc:
            raise UserError(f"controller {self.label!r}: its factory failed for cylinder "
                            f"{cylinder}: {type(exc).__name__}: {exc}") from None
        if not is_controller_object(ctl):
            raise UserError(f"controller {self.label!r}: its factory returned {ctl!r}; allowed: "
                            "an object with reset(measured_m) and __call__(reference_m, "
                            "measured_m, dt_s)")
        return ctl


def _label_of(obj: Any, fallback: str) -> str:
    name = getattr(obj, "name", None)
    if isinstance(name, str) and name:
        return name
    return getattr(obj, "__name__", None) or type(obj).__name__ or fallback


def load_plugin(spec: str) -> Any:
    """The object ``NAME`` of ``PATH.py:NAME`` or ``package.module:NAME``."""
    where, sep, attr = spec.rpartition(":")
    if not sep or not where or not attr:
        raise UserError(f"controller {spec!r} is not allowed; allowed: "
                        f"{', '.join(BUILTIN_NAMES)}, PATH.py:NAME or package.module:NAME")
    if where.endswith(".py") or "/" in where or "\\" in where:
        path = Path(where)
        if not path.is_file():
            raise UserError(f"controller {spec!r}: file {where} not found")
        mod_name = f"rnmujoco_plugin_{abs(hash(str(path.resolve())))}"
        module = sys.modules.get(mod_name)
        if module is None:
            loader_spec = importlib.util.spec_from_file_location(mod_name, path)
            module = importlib.util.module_from_spec(loader_spec)
            sys.modules[mod_name] = module
            try:
                loader_spec.loader.exec_module(module)
            except Exception as exc:
                del sys.modules[mod_name]
                raise UserError(f"controller {spec!r}: importing {where} failed: "
                                f"{type(exc).__name__}: {exc}") from None
    else:
        try:
            module = importlib.import_module(where)
        except ImportError as exc:
            raise UserError(f"controller {spec!r}: cannot import module {where!r} "
                            f"({exc})") from None
    try:
        return getattr(module, attr)
    except AttributeError:
        raise UserError(f"controller {spec!r}: {where} has no {attr!r}") from None


def resolve_controller(controller: Any) -> ControllerChoice:
    """A :class:`ControllerChoice` from a built-in name, a ``PATH.py:NAME`` /
    ``package.module:NAME`` spec, a class or factory ``(cylinder, params) -> controller``, or a
    controller object (copied for each cylinder)."""
    if isinstance(controller, ControllerChoice):
        return controller
    if isinstance(controller, str):
        if controller in BUILTIN_NAMES:
            return ControllerChoice(controller, builtin=controller, spec=controller)
        if ":" not in controller:
            raise UserError(f"unknown controller {controller!r}"
                            f"{did_you_mean(controller, BUILTIN_NAMES)}; allowed: "
                            f"{', '.join(BUILTIN_NAMES)}, PATH.py:NAME or package.module:NAME")
        obj = load_plugin(controller)
        choice = resolve_controller(obj)
        return ControllerChoice(choice.label, choice.builtin, choice.factory, controller)
    if is_controller_object(controller):
        from .base import Controller
        template = controller
        if isinstance(template, Controller) and template.kind in _builtin_kinds():
            label = template.name
        else:
            label = _label_of(type(template), "controller")

        def copy_for(cylinder, params, _t=template):
            return copy.deepcopy(_t)
        copy_for.parameters = getattr(template, "parameters", None)      # type: ignore[attr-defined]
        copy_for.search_space = getattr(template, "search_space", None)  # type: ignore[attr-defined]
        return ControllerChoice(label, factory=copy_for)
    if callable(controller):
        return ControllerChoice(_label_of(controller, "controller"), factory=controller)
    raise UserError(f"controller {controller!r} is not allowed; allowed: a built-in name "
                    f"({', '.join(BUILTIN_NAMES)}), PATH.py:NAME, package.module:NAME, a "
                    "factory (cylinder, params) -> controller, or a controller object")


def _builtin_kinds():
    return BUILTIN_KINDS


def resolve_controllers(text: str) -> list[ControllerChoice]:
    """A command line's ``--controllers`` list: ``all`` (the four built-ins) or names and
    plug-in specs separated by commas; labels must be unique."""
    items = []
    for c in (c.strip() for c in text.split(",")):
        if c == "all":
            items.extend(n for n in BUILTIN_NAMES if n not in items)
        elif c:
            items.append(c)
    if not items:
        raise UserError(f"no controllers given; allowed: {', '.join(BUILTIN_NAMES)}, all, "
                        "PATH.py:NAME or package.module:NAME")
    choices = [resolve_controller(c) for c in items]
    labels = [c.label for c in choices]
    for lab in labels:
        if labels.count(lab) > 1:
            raise UserError(f"controller label {lab!r} appears twice in {text!r}; allowed: "
                            "each controller once")
    return choices
