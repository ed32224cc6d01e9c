"""No code from a config: every ``_target_`` of a composed config is checked against an allowlist before anything
is instantiated, and run names cannot leave the log folder.

``hydra.utils.instantiate`` calls whatever ``_target_`` names, at any depth (``_args_`` items, keyword values,
``model.mapper_kwargs``), so a YAML file or an override string would otherwise run code:
``+trainer.profiler={_target_:builtins.open,file:X,mode:w}`` truncates a file. :func:`check_targets` walks every
node of the job config (dicts and lists, from ``OmegaConf.to_container(cfg, resolve=False)``) and refuses:

* a ``_target_`` that is neither in the exact allowlist (:data:`DEFAULT_ALLOWLIST`: the Lightning classes the
  configs use) nor a *class defined in* the ``esm_lit`` or ``data_modules`` packages. For a prefixed name only
  modules inside those packages are imported, and the object must be a class whose ``__module__`` is in them too
  (``esm_lit.x.subprocess.Popen`` is a class reached through esm_lit but defined in ``subprocess``: refused).
  A ``_target_`` written as an interpolation (``${oc.env:X}``, ``${some.key}``) is resolved and the result checked;
  any other interpolated value is resolved too and, when it yields a node (``${oc.create:...}``, ``${other.node}``),
  that node is walked by the same rules;
* ``_args_`` / ``_partial_`` / ``_recursive_`` / ``_convert_`` in a node without a ``_target_``;
* a ``_target_`` at any depth under a plain-data key (:data:`PLAIN_DATA_KEYS`: the systems' ``*_kwargs`` dicts);
* ``experiment_name`` / ``run_name`` that are not one safe folder name (:func:`check_run_name`).

The ``hydra`` node is Hydra's own and is not walked by :func:`check_targets` (Hydra instantiates its sweeper,
launcher and callbacks and configures logging *before* the job runs, so a check inside the job is too late):
:func:`check_hydra` checks it, and :func:`precheck` composes the config from the command line with Hydra's compose
API and runs every check before ``hydra.main`` starts.

``ESM_LIT_EXTRA_TARGETS`` (comma-separated exact dotted class names, read once when this module is imported, so a
config's ``hydra.job.env_set`` cannot add to it; :func:`check_hydra` also refuses such ``env_set`` keys) extends the
allowlist for test-only classes such as ``tiny_system.TinySystem``.
"""
from __future__ import annotations

import importlib
import inspect
import os
import re
from typing import Any, Collection, Iterable

from omegaconf import DictConfig, ListConfig, OmegaConf

from esm_lit.run.config_errors import compose_error

#: packages whose own classes may be targets
ALLOWED_PREFIXES: tuple[str, ...] = ("esm_lit.", "data_modules.")

#: exact targets outside those packages that conf/ uses (grep '_target_:' conf/)
DEFAULT_ALLOWLIST: frozenset[str] = frozenset({
    "lightning.pytorch.Trainer",
    "lightning.pytorch.callbacks.LearningRateMonitor",
    "lightning.pytorch.callbacks.ModelCheckpoint",
    "lightning.pytorch.callbacks.TQDMProgressBar",
    "lightning.pytorch.loggers.CSVLogger",
    "lightning.pytorch.loggers.TensorBoardLogger",
    "lightning.pytorch.loggers.WandbLogger",
    "lightning.pytorch.profilers.SimpleProfiler",
})

#: exact targets allowed in the ``hydra`` node (sweepers, launchers, samplers); esm_lit classes are allowed too
HYDRA_ALLOWLIST: frozenset[str] = frozenset({
    "hydra._internal.core_plugins.basic_sweeper.BasicSweeper",
    "hydra._internal.core_plugins.basic_launcher.BasicLauncher",
    "hydra_plugins.hydra_optuna_sweeper.optuna_sweeper.OptunaSweeper",
    "optuna.samplers.TPESampler",
})

#: keyword dicts handed to sub-network builders as plain data (grep '_kwargs' src/esm_lit/systems conf/); any other
#: ``model.<name>_kwargs`` is treated as plain data too
PLAIN_DATA_KEYS: tuple[str, ...] = ("model.mapper_kwargs", "model.merge_kwargs", "model.pu_kwargs",
                                    "model.net_kwargs", "model.corrector_kwargs")

#: Hydra's instantiate keys other than _target_
INSTANTIATE_KEYS: tuple[str, ...] = ("_args_", "_partial_", "_recursive_", "_convert_")

#: config keys that become folder names (conf/hydra/default.yaml: ${paths.log_dir}/${experiment_name}/${run_name})
FOLDER_NAME_KEYS: tuple[str, ...] = ("experiment_name", "run_name")

#: hydra.job.env_set keys a config may set (others could switch off safety or inject code into re-launched ranks)
ENV_SET_ALLOWED = re.compile(r"^(WANDB_[A-Z0-9_]+|OMP_NUM_THREADS|MKL_NUM_THREADS|CUDA_VISIBLE_DEVICES)$")

#: Hydra command-line flags that are refused: --experimental-rerun unpickles a file; the others change the config
#: search path or primary config outside what precheck composes (use hydra.searchpath=[file://DIR] instead)
REFUSED_FLAGS: tuple[str, ...] = ("--experimental-rerun", "--config-dir", "-cd", "--config-path", "-cp",
                                  "--config-name", "-cn")

EXTRA_TARGETS: frozenset[str] = frozenset(
    t.strip() for t in os.environ.get("ESM_LIT_EXTRA_TARGETS", "").split(",") if t.strip())

_MODEL_KWARGS = re.compile(r"^model\.\w+_kwargs$")  # any model keyword dict, also ones not listed yet
_NOW = re.compile(r"\$\{now:[^${}]*\}")


class ConfigSecurityError(ValueError):
    """A config node that would run code it should not, or a run name that would leave the log folder."""


# ------------------------------------------------------------------------------------------------------ targets
def _locate_in_packages(target: str, prefixes: tuple[str, ...]) -> Any:
    """The object at dotted ``target``, importing only modules inside ``prefixes``' packages."""
    parts = target.split(".")
    packages = tuple(p.rstrip(".") for p in prefixes)
    obj, i = None, len(parts)
    while i > 0:
        name = ".".join(parts[:i])
        if not (name in packages or name.startswith(prefixes)):
            break
        try:
            obj = importlib.import_module(name)
            break
        except ModuleNotFoundError as e:
            if e.name and not name.startswith(e.name):  # a module inside esm_lit is missing a dependency
                raise ImportError(f"{name}: {e}") from None
            i -= 1
    if obj is None:
        raise ImportError(f"no module of {target!r} in {', '.join(packages)}")
    for attr in parts[i:]:
        obj = getattr(obj, attr)
    return obj


def target_problem(target: Any, allow: Collection[str] = DEFAULT_ALLOWLIST,
                   prefixes: tuple[str, ...] = ALLOWED_PREFIXES) -> str | None:
    """Why ``target`` may not be instantiated, or None when it may."""
    if not isinstance(target, str):
        return f"is a {type(target).__name__}, not a dotted class name"
    if target in allow or target in EXTRA_TARGETS:
        return None
    if not target.startswith(prefixes):
        return "is not allowed"
    try:
        obj = _locate_in_packages(target, prefixes)
    except (ImportError, AttributeError) as e:
        return f"cannot be imported ({e})"
    if not inspect.isclass(obj):
        return "is not a class (only classes of esm_lit/data_modules may be targets)"
    packages = tuple(p.rstrip(".") for p in prefixes)
    mod = getattr(obj, "__module__", "") or ""
    if not (mod in packages or mod.startswith(prefixes)):
        return f"is {mod}.{obj.__qualname__}, a class defined outside {'/'.join(packages)}"
    return None


def _allowed_text(allow: Collection[str], prefixes: tuple[str, ...]) -> str:
    return ", ".join([f"classes of {p}*" for p in prefixes] + sorted(set(allow) | EXTRA_TARGETS))


def _join(path: str, key: Any) -> str:
    if isinstance(key, int):
        return f"{path}[{key}]"
    return f"{path}.{key}" if path else str(key)


class _Walker:
    def __init__(self, allow: Collection[str], prefixes: tuple[str, ...], plain: Iterable[str]):
        self.allow, self.prefixes, self.plain = allow, prefixes, tuple(plain)

    def is_plain(self, path: str) -> bool:
        return path in self.plain or bool(_MODEL_KWARGS.match(path))

    def refuse(self, msg: str) -> None:
        raise ConfigSecurityError(msg)

    def walk(self, raw: Any, live: Any, path: str, plain_root: str | None, depth: int = 0) -> None:
        """``raw``: the unresolved container at ``path``; ``live``: the same node in the DictConfig (to resolve
        single values) or None; ``plain_root``: the plain-data key above, if any."""
        if depth > 64:
            self.refuse(f"{path}: config nested deeper than 64 levels")
        if isinstance(raw, dict):
            self._check_dict(raw, live, path, plain_root)
            for key, value in raw.items():
                if key == "_target_":
                    continue
                child = _join(path, key)
                root = plain_root or (child if self.is_plain(child) else None)
                self.walk(value, _child(live, key), child, root, depth + 1)
        elif isinstance(raw, list):
            for i, value in enumerate(raw):
                self.walk(value, _child(live, i), _join(path, i), plain_root, depth + 1)
        elif isinstance(raw, str) and "${" in raw and live is not None:
            resolved = _resolve(live)
            if isinstance(resolved, (DictConfig, ListConfig)):  # ${other.node}, ${oc.create:...}: walk the result
                self.walk(_container(resolved), resolved, path, plain_root, depth + 1)

    def _check_dict(self, raw: dict, live: Any, path: str, plain_root: str | None) -> None:
        if "_target_" not in raw:
            extra = [k for k in INSTANTIATE_KEYS if k in raw]
            if extra:
                self.refuse(f"{_join(path, extra[0])} is only allowed in a node with an allowed _target_")
            return
        key = _join(path, "_target_")
        if plain_root is not None:
            self.refuse(f"{key}={raw['_target_']} is not allowed: {plain_root} is plain data (keyword arguments) "
                        f"and may hold no _target_ at any depth")
        target = raw["_target_"]
        if isinstance(target, str) and "${" in target:
            try:
                target = live["_target_"]  # resolves this one value
            except Exception as e:
                self.refuse(f"{key}={raw['_target_']} cannot be resolved ({type(e).__name__}); a _target_ must be "
                            f"an allowed class name")
            if isinstance(target, str) and "${" in target:
                self.refuse(f"{key}={raw['_target_']} resolves to another interpolation; refusing it")
        problem = target_problem(target, self.allow, self.prefixes)
        if problem:
            shown = target if target == raw["_target_"] else f"{raw['_target_']} (= {target})"
            self.refuse(f"{key}={shown} {problem}; allowed: {_allowed_text(self.allow, self.prefixes)}")


def _child(live: Any, key: Any) -> Any:
    """The child node of a DictConfig/ListConfig (unresolved), or None."""
    if not isinstance(live, (DictConfig, ListConfig)):
        return None
    try:
        return live._get_node(key)
    except Exception:
        return None


def _resolve(node: Any) -> Any:
    """The value an interpolation node resolves to (a node for ${a.b} / ${oc.create:...}), or None if it cannot
    be resolved here (then instantiate cannot resolve it either)."""
    try:
        out = node._dereference_node()
    except Exception:
        return None
    if isinstance(out, (DictConfig, ListConfig)):
        return out
    return None


def _container(node: DictConfig | ListConfig) -> Any:
    return OmegaConf.to_container(node, resolve=False)


def check_targets(cfg: DictConfig, allow: Collection[str] = DEFAULT_ALLOWLIST, *,
                  prefixes: tuple[str, ...] = ALLOWED_PREFIXES,
                  plain_data: Iterable[str] = PLAIN_DATA_KEYS) -> None:
    """Raise ConfigSecurityError (a ValueError) naming the config path of the first node of ``cfg`` that could
    run code: see the module docstring. Also checks ``experiment_name``/``run_name`` (:func:`check_run_names`).
    The top-level ``hydra`` node, if present, is skipped (:func:`check_hydra`). Imports nothing outside
    ``prefixes``' packages; call it before any ``instantiate``."""
    walker = _Walker(allow, prefixes, plain_data)
    raw = OmegaConf.to_container(cfg, resolve=False)
    for key, value in raw.items():
        if key == "hydra":
            continue
        walker.walk(value, _child(cfg, key), str(key), str(key) if walker.is_plain(str(key)) else None, 1)
    check_run_names(cfg)


# ---------------------------------------------------------------------------------------------------- run names
def check_run_name(name: Any, key: str = "run_name") -> str:
    """``name`` (a resolved value, or the unresolved text of the config value) if it is one folder name: not empty,
    not ``.``/``..``, no ``/`` or ``\\``, no control characters, at most 255 bytes, and no interpolation other than
    ``${now:FORMAT}``; else ConfigSecurityError naming ``key``."""
    if not isinstance(name, str):
        raise ConfigSecurityError(f"{key}={name!r}: must be a string (one folder name)")
    if "${" in _NOW.sub("", name):
        raise ConfigSecurityError(f"{key}={name}: only ${{now:FORMAT}} may be interpolated in a folder name")
    shown = name
    if not name.strip():
        raise ConfigSecurityError(f"{key}={name!r}: empty; give a folder name")
    if name.strip() in (".", ".."):
        raise ConfigSecurityError(f"{key}={shown}: not a folder name (would leave the log folder)")
    bad = [c for c in name if c in "/\\" or ord(c) < 32 or ord(c) == 127]
    if bad or (os.sep in name) or (os.altsep and os.altsep in name) or os.path.isabs(name):
        raise ConfigSecurityError(f"{key}={shown!r}: a folder name may not contain {bad[0] if bad else os.sep!r} "
                                  f"(runs live in <log_dir>/<experiment_name>/<run_name>)")
    if len(name.encode()) > 255:
        raise ConfigSecurityError(f"{key}: {len(name.encode())} bytes; a folder name has at most 255")
    return name


def check_run_names(cfg: DictConfig) -> None:
    """:func:`check_run_name` on the unresolved and on the resolved ``experiment_name`` and ``run_name``."""
    raw = OmegaConf.to_container(cfg, resolve=False)
    for key in FOLDER_NAME_KEYS:
        if key not in raw:
            continue
        check_run_name(raw[key], key)
        if OmegaConf.is_interpolation(cfg, key):
            try:
                value = cfg[key]
            except Exception:  # ${now:} outside Hydra: the unresolved check above is what matters
                continue
            check_run_name(value, key)


# -------------------------------------------------------------------------------------------------------- hydra
def check_hydra(hydra_cfg: DictConfig | dict, allow: Collection[str] = HYDRA_ALLOWLIST) -> None:
    """Check the ``hydra`` node: every ``_target_`` (sweeper, launcher, sampler, callbacks) in ``allow`` or an
    esm_lit class; ``job_logging``/``hydra_logging`` without ``()`` factories and with ``logging.*`` handler
    classes only; ``job.env_set`` keys matching :data:`ENV_SET_ALLOWED`. Raises ConfigSecurityError naming the
    path."""
    raw = hydra_cfg if isinstance(hydra_cfg, dict) else OmegaConf.to_container(hydra_cfg, resolve=False)
    live = hydra_cfg if isinstance(hydra_cfg, DictConfig) else None
    walker = _Walker(allow, ALLOWED_PREFIXES, ())
    for key in ("sweeper", "launcher", "callbacks"):
        if key in raw:
            walker.walk(raw[key], _child(live, key), f"hydra.{key}", None, 1)
    for key in ("job_logging", "hydra_logging"):
        _check_logging(raw.get(key), f"hydra.{key}")
    env = ((raw.get("job") or {}).get("env_set")) or {}
    for name in env:
        if not ENV_SET_ALLOWED.match(str(name)):
            raise ConfigSecurityError(f"hydra.job.env_set.{name} is not allowed (only {ENV_SET_ALLOWED.pattern})")


def _check_logging(node: Any, path: str) -> None:
    """logging.config.dictConfig calls ``()`` factories and ``class`` values: only logging's own classes."""
    if isinstance(node, dict):
        for k, v in node.items():
            p = _join(path, k)
            if k == "()":
                raise ConfigSecurityError(f"{p}={v}: logging factories ('()') are not allowed")
            if k == "class" and not (isinstance(v, str) and re.fullmatch(r"logging(\.handlers)?\.\w+", v)):
                raise ConfigSecurityError(f"{p}={v}: only logging.* / logging.handlers.* classes are allowed")
            _check_logging(v, p)
    elif isinstance(node, list):
        for i, v in enumerate(node):
            _check_logging(v, _join(path, i))


# ----------------------------------------------------------------------------------------------- command line
def check_argv(argv: list[str]) -> None:
    """Refuse Hydra flags that load a pickle (``--experimental-rerun``) or bypass :func:`precheck`'s composition."""
    for a in argv:
        flag = a.split("=", 1)[0]
        if flag in REFUSED_FLAGS:
            hint = ("it unpickles a file" if flag == "--experimental-rerun"
                    else "use hydra.searchpath=[file://DIR] to add config files")
            raise ConfigSecurityError(f"{flag}: not accepted by esm-lit ({hint})")


#: Hydra flags followed by a value (``--cfg job``); the value is not an override
VALUE_FLAGS: tuple[str, ...] = ("--cfg", "-c", "--package", "-p", "--info", "--config-path", "-cp", "--config-name",
                                "-cn", "--config-dir", "-cd", "--experimental-rerun")


def overrides_of(argv: list[str]) -> list[str]:
    """The overrides of ``argv``: every argument but Hydra's flags and their values (``--cfg job``)."""
    out, i = [], 0
    while i < len(argv):
        a = argv[i]
        if a.startswith("-"):
            if a in VALUE_FLAGS and i + 1 < len(argv) and not argv[i + 1].startswith("-") and (
                    a != "--info" or "=" not in argv[i + 1]):
                i += 1
        else:
            out.append(a)
        i += 1
    return out


def is_multirun(argv: list[str]) -> bool:
    """Whether ``argv`` asks for a sweep: ``-m``/``--multirun``, ``hydra.mode=MULTIRUN`` or an ``hparams_search``
    (whose config sets that mode)."""
    return any(a in ("-m", "--multirun") or a.lstrip("+~").startswith(("hydra.mode=", "hparams_search="))
               for a in argv)


def precheck(config_name: str, argv: list[str]) -> None:
    """Compose ``config_name`` with ``argv``'s overrides and run check_argv, check_hydra and check_targets, before
    ``hydra.main`` instantiates anything. Without a sweep (:func:`is_multirun`), an override that does not parse or
    a config that does not compose (a misspelt key, a wrong type, ``key=a,b``) is a ValueError of one line naming
    the key (``config_errors.compose_error``). In a sweep, the sweep overrides are left out (each job's config is
    checked by :func:`check_targets` inside the job) and a config that does not compose is left for Hydra to
    report."""
    from hydra import compose, initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra
    from hydra.core.override_parser.overrides_parser import OverridesParser

    from esm_lit.config import conf_dir, register_schemas
    check_argv(argv)
    multirun = is_multirun(argv)
    overrides = overrides_of(argv)
    parser = OverridesParser.create()
    try:
        parsed = parser.parse_overrides(overrides)
    except Exception:
        if multirun:
            return  # Hydra reports the syntax error
        for o in overrides:  # name the override that does not parse
            try:
                parser.parse_overrides([o])
            except Exception as e:
                first = next((ln.strip() for ln in str(e).splitlines() if ln.strip()), type(e).__name__)
                raise ValueError(f"{o!r} does not parse as key=value: {first}") from None
        raise
    overrides = [o.input_line for o in parsed if not (multirun and o.is_sweep_override())]
    register_schemas()
    try:
        from esm_lit.config.resolvers import register_resolvers
        register_resolvers()
    except ImportError:
        pass
    gh = GlobalHydra.instance()
    was = gh.is_initialized()
    if was:
        return  # inside a running Hydra app (DDP rank, nested call): the job-level check_targets applies
    try:
        with initialize_config_dir(config_dir=str(conf_dir()), version_base="1.3"):
            try:
                cfg = compose(config_name=config_name, overrides=overrides, return_hydra_config=True)
            except Exception as e:
                if multirun:
                    return
                raise ValueError(compose_error(e)) from None
            check_hydra(cfg.hydra)
            check_targets(cfg)
    finally:
        GlobalHydra.instance().clear()
