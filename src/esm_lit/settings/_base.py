"""The machinery of the settings definitions: typed dataclasses with defaults, read from a dict with the bad key
named, written back as plain types (what a checkpoint saves, ``torch.load(weights_only=True)`` reads).

* ``setting(default, follows=False, at_eval=False)``: a field; ``follows``: an architecture key that, left unset
  (None), takes the value the part checkpoint was trained with; ``at_eval``: an evaluation may change it without
  retraining (``esm-lit validate|test ckpt_path=... model.<key>=...`` is honoured, not refused as a clash);
* ``Settings``: the base of every definition (``keys``, ``defaults``, ``from_dict``, ``validate``, ``asdict``);
* ``compose(name, groups)``: one flat definition from several (the ESMN's, the systems'), each group's fields
  under the flat key names users and checkpoints use (``model.lam``, ``model.pu_dim``);
* ``keyword_defaults`` / ``signature``: what a system's ``__init__(**settings)`` takes (the definition's keys and
  defaults, some left unset as None to follow a checkpoint), for ``inspect.signature`` and Hydra's key checks.
"""
from __future__ import annotations

import copy
import dataclasses
import inspect
import numbers
import types
import typing
from collections.abc import Mapping
from typing import Any, ClassVar, Iterable, Union

FOLLOWS = "follows"
AT_EVAL = "at_eval"


class UnknownSetting(TypeError, ValueError):
    """A key the definition does not have (a TypeError like an unknown keyword argument, and a ValueError)."""


def setting(default: Any, *, follows: bool = False, at_eval: bool = False) -> Any:
    """A settings field with ``default`` (a dict or list default is copied per instance)."""
    meta = {FOLLOWS: follows, AT_EVAL: at_eval}
    if isinstance(default, (dict, list)):
        return dataclasses.field(default_factory=lambda: copy.deepcopy(default), metadata=meta)
    return dataclasses.field(default=default, metadata=meta)


def _plain(value: Any) -> Any:
    """A copy made of plain types only (dicts, lists, tuples, str, numbers, bool, None)."""
    if isinstance(value, Mapping):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, tuple):
        return tuple(_plain(v) for v in value)
    if isinstance(value, list):
        return [_plain(v) for v in value]
    return value


def _is_optional(tp: Any) -> bool:
    return typing.get_origin(tp) in (Union, types.UnionType) and type(None) in typing.get_args(tp)


def type_error(key: str, value: Any, tp: Any) -> str | None:
    """Why ``value`` is not a ``tp`` (None when it is): int (not bool), float (any real number but bool), str,
    bool, dict (any mapping), tuple[...] (a tuple or list of that length), Optional[...], Any."""
    if tp is Any:
        return None
    if _is_optional(tp):
        if value is None:
            return None
        tp = next(a for a in typing.get_args(tp) if a is not type(None))
    origin = typing.get_origin(tp) or tp
    ok = {int: lambda v: isinstance(v, numbers.Integral) and not isinstance(v, bool),
          float: lambda v: isinstance(v, numbers.Real) and not isinstance(v, bool),
          bool: lambda v: isinstance(v, bool), str: lambda v: isinstance(v, str),
          dict: lambda v: isinstance(v, Mapping)}
    if origin in ok:
        return None if ok[origin](value) else f"expected {origin.__name__}"
    if origin is tuple:
        args = typing.get_args(tp)
        if not isinstance(value, (tuple, list)):
            return "expected a list"
        if args and args[-1] is not Ellipsis and len(value) != len(args):
            return f"expected {len(args)} values"
        return next((f"item {i}: {e}" for i, v in enumerate(value)
                     if (e := type_error(key, v, args[0] if args[-1] is Ellipsis else args[i]))), None)
    return None


class Settings:
    """Base of the settings dataclasses (see the module docstring)."""

    #: group name -> (definition, {its field: flat key}) of a composed definition (``compose``); {} otherwise
    GROUPS: ClassVar[dict[str, tuple[type, dict[str, str]]]] = {}

    @classmethod
    def fields(cls) -> tuple[dataclasses.Field, ...]:
        return dataclasses.fields(cls)

    @classmethod
    def keys(cls) -> tuple[str, ...]:
        """The field names, in order."""
        return tuple(f.name for f in dataclasses.fields(cls))

    @classmethod
    def types(cls) -> dict[str, Any]:
        """Field name -> its type (resolved)."""
        hints = typing.get_type_hints(cls)
        return {k: hints[k] for k in cls.keys()}

    @classmethod
    def defaults(cls) -> dict[str, Any]:
        """Field name -> default (plain types)."""
        return cls().asdict()

    @classmethod
    def follow_keys(cls) -> tuple[str, ...]:
        """The architecture keys that follow a part checkpoint when left unset (``setting(follows=True)``)."""
        return tuple(f.name for f in dataclasses.fields(cls) if f.metadata.get(FOLLOWS))

    @classmethod
    def eval_keys(cls) -> frozenset[str]:
        """The keys an evaluation may change without retraining (``setting(at_eval=True)``)."""
        return frozenset(f.name for f in dataclasses.fields(cls) if f.metadata.get(AT_EVAL))

    @classmethod
    def check_keys(cls, values: Mapping[str, Any], prefix: str = "model.") -> None:
        """UnknownSetting naming the first key of ``values`` the definition does not have."""
        known = set(cls.keys())
        for k in values:
            if k not in known:
                raise UnknownSetting(f"{prefix}{k}: {cls.__name__} has no setting {k!r} (known: {sorted(known)})")

    @classmethod
    def from_dict(cls, values: Mapping[str, Any], prefix: str = "model.", unset: bool = False):
        """An instance from ``values`` (missing keys take their defaults); UnknownSetting for a key the definition
        lacks, ValueError naming ``<prefix><key>`` for a value of the wrong type (``validate``). ``unset``: a
        ``follows`` key may be None (not yet filled from a checkpoint)."""
        cls.check_keys(values, prefix)
        out = cls(**{k: values[k] for k in values})
        out.validate(prefix, unset=unset)
        return out

    def validate(self, prefix: str = "model.", unset: bool = False) -> None:
        """ValueError naming ``<prefix><key>`` for a value of the wrong type; subclasses add range checks
        (``_check``). ``unset``: as ``from_dict``."""
        follows = set(self.follow_keys()) if unset else set()
        for key, tp in self.types().items():
            value = getattr(self, key)
            if value is None and key in follows:
                continue
            why = type_error(key, value, tp)
            if why:
                raise ValueError(f"{prefix}{key}={value!r}: {why}")
        self._check(prefix)
        for group in self.GROUPS:  # a composed definition: each group's own range checks
            self.part(group)._check(prefix)

    def _check(self, prefix: str) -> None:
        """Range checks of a definition (none by default)."""

    def asdict(self) -> dict[str, Any]:
        """Field name -> value, plain types (copies)."""
        return {k: _plain(getattr(self, k)) for k in self.keys()}

    def replace(self, **changes: Any):
        """A copy with ``changes`` (keys checked)."""
        self.check_keys(changes)
        return dataclasses.replace(self, **changes)

    def part(self, group: str):
        """The ``group``'s own definition filled from this composed one (e.g. ``esmn.part("bvu")`` -> BVUSettings)."""
        cls, keymap = self.GROUPS[group]
        return cls(**{own: getattr(self, flat) for own, flat in keymap.items()})

    @classmethod
    def group_keys(cls, *groups: str) -> tuple[str, ...]:
        """The flat keys of ``groups`` (in order, each once)."""
        out: dict[str, None] = {}
        for g in groups:
            out.update(dict.fromkeys(cls.GROUPS[g][1].values()))
        return tuple(out)


def _copy_field(f: dataclasses.Field) -> dataclasses.Field:
    if f.default_factory is not dataclasses.MISSING:
        return dataclasses.field(default_factory=f.default_factory, metadata=f.metadata)
    return dataclasses.field(default=f.default, metadata=f.metadata)


def _default(f: dataclasses.Field) -> Any:
    return f.default_factory() if f.default_factory is not dataclasses.MISSING else f.default


def compose(name: str, groups: Mapping[str, type | tuple[type, Mapping[str, str]]], module: str,
            doc: str = "", defaults: Mapping[str, Any] | None = None) -> type:
    """A flat Settings dataclass ``name`` with the fields of every group in order: ``groups`` maps a group name to
    its definition, or to (definition, {field: flat key}) to rename some of its fields. A flat key two groups share
    (e.g. ``image_size`` of the BVU and the place unit) must have the same type and default in both; it appears
    once (ValueError otherwise). ``defaults``: flat key -> this composition's own default (e.g. a system whose
    learning rate differs), the field otherwise as its group defines it."""
    own = dict(defaults or {})
    fields, seen, resolved = [], {}, {}
    for group, spec in groups.items():
        cls, rename = (spec, {}) if isinstance(spec, type) else spec
        hints = typing.get_type_hints(cls)
        keymap = {}
        for f in dataclasses.fields(cls):
            flat = rename.get(f.name, f.name)
            keymap[f.name] = flat
            if flat in seen:
                tp, d = seen[flat]
                if tp != hints[f.name] or d != _default(f):
                    raise ValueError(f"{name}: {flat!r} of group {group!r} ({hints[f.name]} = {_default(f)!r}) "
                                     f"differs from an earlier group's ({tp} = {d!r})")
                continue
            seen[flat] = (hints[f.name], _default(f))
            fields.append((flat, hints[f.name], setting(own.pop(flat), **{k: bool(f.metadata.get(k)) for k in
                                                                          (FOLLOWS, AT_EVAL)})
                           if flat in own else _copy_field(f)))
        resolved[group] = (cls, keymap)
    if own:
        raise ValueError(f"{name}: defaults for keys it does not have: {sorted(own)}")
    out = dataclasses.make_dataclass(name, fields, bases=(Settings,), namespace={"GROUPS": resolved})
    out.__module__, out.__doc__ = module, doc or out.__doc__
    return out


def keyword_defaults(cls: type, unset: Iterable[str] = ()) -> dict[str, Any]:
    """The keyword defaults of a system taking ``cls``'s keys: its defaults, None for the keys in ``unset``
    (settings that follow a checkpoint when not given)."""
    none = set(unset)
    return {k: (None if k in none else v) for k, v in cls.defaults().items()}


def signature(cls: type, unset: Iterable[str] = ()) -> inspect.Signature:
    """``(self, *, key: type = default, ...)`` of a system taking ``cls``'s keys (``keyword_defaults``)."""
    types_ = cls.types()
    params = [inspect.Parameter("self", inspect.Parameter.POSITIONAL_OR_KEYWORD)]
    params += [inspect.Parameter(k, inspect.Parameter.KEYWORD_ONLY, default=v, annotation=types_[k])
               for k, v in keyword_defaults(cls, unset).items()]
    return inspect.Signature(params)


def takes(cls: type, unset: Iterable[str] = ()):
    """Class decorator: the system's ``__init__(self, **settings)`` shows ``signature(cls, unset)`` (what
    ``inspect.signature`` and the config checks see).

    That ``__init__`` must call its base's ``__init__`` by name (``L.LightningModule.__init__(self)``), not with
    the zero-argument ``super()``: Lightning's ``save_hyperparameters`` reads the locals of an ``__init__`` frame
    that has a ``__class__`` cell by that class's signature, which names keys ``**settings`` holds (TypeError at
    decoration otherwise)."""
    def deco(system: type) -> type:
        if "__class__" in system.__init__.__code__.co_freevars:
            raise TypeError(f"{system.__name__}.__init__ uses super(): call the base's __init__ by name "
                            f"(settings._base.takes)")
        system.__init__.__signature__ = signature(cls, unset)
        return system
    return deco
