"""
rl-baselines3-zoo integration (DESIGN piece 6): ``gae_trpo`` as a zoo algorithm, the YAML files shipped
with the package, safe reading and validation of configuration files, the Optuna sampler, loading trained
runs back, and learning-curve plots.

Nothing here changes rl-zoo3: :func:`register` adds ``gae_trpo`` to the zoo's own ``ALGOS``,
``HYPERPARAMS_SAMPLER`` and ``HYPERPARAMS_CONVERTER`` dictionaries (its documented extension points), and
the command line (:mod:`sb3_gae.cli`) hands our YAML to ``ExperimentManager`` through its ``-conf`` option.
"""

from __future__ import annotations

import ast
import difflib
import glob
import inspect
import os
import re
import shutil
import tempfile
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import yaml

if TYPE_CHECKING:
    import optuna
    from stable_baselines3.common.base_class import BaseAlgorithm
    from stable_baselines3.common.vec_env import VecEnv

#: name of the algorithm in rl-zoo3 (``--algo gae_trpo``, ``zoo_hyperparams/gae_trpo.yml``)
ALGO_NAME = "gae_trpo"

# --------------------------------------------------------------------------------------------------------------
# Where the YAML files are
# --------------------------------------------------------------------------------------------------------------


def hyperparams_dir() -> Path:
    """
    The folder of sb3-gae's rl-zoo3 YAML files: ``sb3_gae/zoo_hyperparams`` in an installed wheel (setup.cfg maps
    the top-level ``zoo_hyperparams/`` folder there), else the checkout's top-level ``zoo_hyperparams/`` (source
    tree and editable installs). rl-zoo3 finds its own ``hyperparams/`` folder the same way.

    :return: the folder (it exists)
    """
    package_dir = Path(__file__).resolve().parent
    for candidate in (package_dir / "zoo_hyperparams", package_dir.parent / "zoo_hyperparams"):
        if candidate.is_dir() and any(candidate.glob("*.yml")):
            return candidate
    raise FileNotFoundError(
        f"sb3-gae's zoo_hyperparams folder is missing: looked in {package_dir / 'zoo_hyperparams'} and "
        f"{package_dir.parent / 'zoo_hyperparams'}; reinstall the package"
    )


def hyperparams_file(algo: str) -> Path | None:
    """
    :param algo: a zoo algorithm name (``gae_trpo``, ``ppo``, ``trpo``, ...)
    :return: sb3-gae's YAML file for ``algo``, or None when sb3-gae ships none
    """
    path = hyperparams_dir() / f"{algo}.yml"
    return path if path.is_file() else None


def default_config(algo: str, env_id: str) -> Path | None:
    """
    The configuration ``sb3-gae train`` uses when no ``-conf`` is given: sb3-gae's own file for ``algo`` if it
    holds an entry for ``env_id`` or a ``default:`` entry, otherwise None (rl-zoo3 then reads its own
    ``hyperparams/<algo>.yml``, so every baseline the zoo knows runs through the same command).

    :param algo: zoo algorithm name
    :param env_id: Gymnasium id
    :return: path of the YAML file or None
    """
    path = hyperparams_file(algo)
    if path is None:
        return None
    entries = load_hyperparams_file(path)
    return path if env_id in entries or "default" in entries else None


# --------------------------------------------------------------------------------------------------------------
# Registration in rl-zoo3
# --------------------------------------------------------------------------------------------------------------


def register() -> None:
    """Register ``gae_trpo`` in rl-zoo3's ``ALGOS``, ``HYPERPARAMS_SAMPLER`` and ``HYPERPARAMS_CONVERTER`` (idempotent)."""
    from rl_zoo3.hyperparams_opt import HYPERPARAMS_CONVERTER, HYPERPARAMS_SAMPLER
    from rl_zoo3.utils import ALGOS

    from sb3_gae import GAETRPO

    ALGOS[ALGO_NAME] = GAETRPO
    HYPERPARAMS_SAMPLER[ALGO_NAME] = sample_gae_trpo_params
    HYPERPARAMS_CONVERTER[ALGO_NAME] = convert_gae_trpo_params


# --------------------------------------------------------------------------------------------------------------
# Optuna sampler (``-optimize``)
# --------------------------------------------------------------------------------------------------------------

#: λ values tried by ``-optimize``: the paper's sweep over [0, 1], both limits included, dense in [0.9, 1] (§6.3)
GAE_LAMBDA_CHOICES = (0.0, 0.5, 0.8, 0.9, 0.92, 0.94, 0.96, 0.97, 0.98, 0.99, 1.0)
#: λ_v values: 1.0 is the Monte-Carlo target of Eq. 25 (the paper's choice), below 1 the TD(λ) target of the §5 footnote
VF_LAMBDA_CHOICES = (0.9, 0.95, 0.98, 1.0)
#: named networks, policy and value alike (never shared); "paper" is §6.2's two hidden layers of 50 units
NET_ARCH_CHOICES: dict[str, list[int]] = {"paper": [50, 50], "small": [64, 64], "medium": [256, 256]}
ACTIVATION_CHOICES = ("relu", "tanh")


def sample_gae_trpo_params(
    trial: optuna.Trial, n_actions: int, n_envs: int, additional_args: dict[str, Any]
) -> dict[str, Any]:
    """
    Optuna sampler for GAETRPO, with rl-zoo3's sampler signature: λ, λ_v, δ (``target_kl``), ε
    (``vf_target_kl``), ``n_steps`` and the network. γ is not searched: the paper uses 0.99 everywhere and
    the YAML entry's γ stays.

    :param trial: the Optuna trial
    :param n_actions: action dimension (unused, part of the zoo's signature)
    :param n_envs: number of environments (unused: ``n_steps`` is per environment)
    :param additional_args: zoo extras (unused)
    :return: GAETRPO keyword arguments
    """
    sampled: dict[str, Any] = {
        "gae_lambda": trial.suggest_categorical("gae_lambda", GAE_LAMBDA_CHOICES),
        "vf_lambda": trial.suggest_categorical("vf_lambda", VF_LAMBDA_CHOICES),
        "target_kl": trial.suggest_float("target_kl", 1e-3, 0.1, log=True),
        "vf_target_kl": trial.suggest_float("vf_target_kl", 1e-3, 0.5, log=True),
        # 2**8 = 256 to 2**13 = 8192 steps per environment and iteration
        "n_steps_pow": trial.suggest_int("n_steps_pow", 8, 13),
        "net_arch": trial.suggest_categorical("net_arch", list(NET_ARCH_CHOICES)),
        "activation_fn": trial.suggest_categorical("activation_fn", ACTIVATION_CHOICES),
    }
    trial.set_user_attr("n_steps", 2 ** sampled["n_steps_pow"])
    return convert_gae_trpo_params(sampled)


def convert_gae_trpo_params(sampled_params: dict[str, Any]) -> dict[str, Any]:
    """
    Turn the raw values of a trial (``n_steps_pow``, a network name, an activation name) into GAETRPO keyword
    arguments; rl-zoo3 calls it through ``HYPERPARAMS_CONVERTER`` when ``--trial-id`` loads a trial back.

    :param sampled_params: the trial's parameters
    :return: GAETRPO keyword arguments
    """
    from torch import nn

    params = dict(sampled_params)
    if "n_steps_pow" in params:
        params["n_steps"] = 2 ** int(params.pop("n_steps_pow"))
    policy_kwargs: dict[str, Any] = {}
    if "net_arch" in params:
        layers = NET_ARCH_CHOICES[params.pop("net_arch")]
        policy_kwargs["net_arch"] = {"pi": list(layers), "vf": list(layers)}
    if "activation_fn" in params:
        policy_kwargs["activation_fn"] = {"relu": nn.ReLU, "tanh": nn.Tanh}[params.pop("activation_fn")]
    if policy_kwargs:
        params["policy_kwargs"] = policy_kwargs
    return params


# --------------------------------------------------------------------------------------------------------------
# Safe reading and validation of zoo YAML
# --------------------------------------------------------------------------------------------------------------


class ZooConfigError(ValueError):
    """A zoo configuration file (or a ``-params`` override) that cannot be used; the message names file, entry and key."""


class StrictSafeLoader(yaml.SafeLoader):
    """``yaml.SafeLoader`` that also rejects a key written twice in one mapping (PyYAML keeps the last silently)."""

    def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> dict[Any, Any]:
        seen: dict[Any, int] = {}
        for key_node, _ in node.value:
            if key_node.tag == "tag:yaml.org,2002:merge":
                continue  # `<<: *anchor` merge keys may repeat and be overridden: that is the point of them
            key = self.construct_object(key_node, deep=True)
            if key in seen:
                raise yaml.constructor.ConstructorError(
                    None,
                    None,
                    f"key {key!r} appears twice in one mapping (first on line {seen[key]})",
                    key_node.start_mark,
                )
            seen[key] = key_node.start_mark.line + 1
        return super().construct_mapping(node, deep=deep)


#: keys rl-zoo3's ExperimentManager consumes itself (they never reach the algorithm's constructor)
ZOO_KEYS: dict[str, str] = {
    "n_timesteps": "training budget in environment steps (required)",
    "n_envs": "number of parallel environments",
    "normalize": "VecNormalize: true/false, a dict of its arguments, or a string evaluated as Python",
    "env_kwargs": "keyword arguments of the environment constructor",
    "env_wrapper": "Gymnasium wrapper class path(s), imported",
    "vec_env_wrapper": "VecEnv wrapper class path(s), imported",
    "frame_stack": "number of frames stacked by VecFrameStack",
    "callback": "callback class path(s), imported and instantiated",
    "monitor_kwargs": "keyword arguments of the Monitor wrapper (a string is evaluated as Python)",
}
#: zoo keys only for algorithms that take ``action_noise``
NOISE_KEYS: dict[str, str] = {"noise_type": "action noise (off-policy algorithms)", "noise_std": "action noise scale"}
#: constructor arguments the zoo sets from its command line: a YAML value would clash with them
RESERVED_KEYS: dict[str, str] = {
    "env": "--env",
    "tensorboard_log": "--tensorboard-log",
    "seed": "--seed",
    "verbose": "--verbose",
    "device": "--device",
    "_init_setup_model": "(internal)",
}
#: string fields rl-zoo3 passes to Python's ``eval`` (``normalize``: in training and when a run is loaded back)
EVALUATED_KEYS = ("policy_kwargs", "replay_buffer_class", "replay_buffer_kwargs", "monitor_kwargs", "normalize")
#: fields whose value names Python objects that rl-zoo3 imports (and, for callbacks and wrappers, instantiates)
IMPORTED_KEYS = ("policy", "env_wrapper", "vec_env_wrapper", "callback")
#: fields where rl-zoo3 reads ``lin_<x>`` strings as linear schedules
SCHEDULE_KEYS = ("learning_rate", "clip_range", "clip_range_vf", "delta_std")


def _algo_class(algo: str) -> type[BaseAlgorithm]:
    from rl_zoo3.utils import ALGOS

    register()
    if algo not in ALGOS:
        raise ZooConfigError(f"unknown algorithm {algo!r}; rl-zoo3 knows {sorted(ALGOS)}")
    return ALGOS[algo]


def algo_parameters(algo: str) -> dict[str, inspect.Parameter]:
    """
    :param algo: zoo algorithm name
    :return: the constructor parameters of the algorithm class, by name (``self`` and ``**kwargs`` left out)
    """
    signature = inspect.signature(_algo_class(algo).__init__)
    return {
        name: param
        for name, param in signature.parameters.items()
        if name != "self" and param.kind not in (param.VAR_KEYWORD, param.VAR_POSITIONAL)
    }


def accepted_keys(algo: str) -> set[str]:
    """
    :param algo: zoo algorithm name
    :return: every key a YAML entry for ``algo`` may hold: the zoo's own keys plus the algorithm's constructor
        arguments, less those the zoo sets from its command line
    """
    params = algo_parameters(algo)
    keys = set(ZOO_KEYS) | (set(params) - set(RESERVED_KEYS))
    if "action_noise" in params:
        keys |= set(NOISE_KEYS)
    return keys


def _where(path: str | os.PathLike[str], entry: str, key: str | None, line: int | None) -> str:
    location = f"{os.fspath(path)}:{line}" if line else os.fspath(path)
    return f"{location}: entry {entry!r}" + (f", key {key!r}" if key is not None else "")


def _key_lines(text: str) -> dict[tuple[str, str | None], int]:
    """Line numbers of the top-level entries and of the keys written in each (1-based), for error messages."""
    lines: dict[tuple[str, str | None], int] = {}
    try:
        root = yaml.compose(text, Loader=yaml.SafeLoader)
    except yaml.YAMLError:
        return lines
    if not isinstance(root, yaml.MappingNode):
        return lines
    for entry_node, value_node in root.value:
        entry = str(entry_node.value)
        lines[(entry, None)] = entry_node.start_mark.line + 1
        if isinstance(value_node, yaml.MappingNode):
            for key_node, _ in value_node.value:
                lines.setdefault((entry, str(key_node.value)), key_node.start_mark.line + 1)
    return lines


def load_hyperparams_file(path: str | os.PathLike[str]) -> dict[str, dict[str, Any]]:
    """
    Read a zoo YAML file with a safe loader (no Python tags; a key written twice is an error).

    :param path: the YAML file
    :return: env id -> entry (merge keys resolved)
    :raises ZooConfigError: on a syntax error, a non-mapping document or a non-mapping entry
    """
    text = Path(path).read_text(encoding="utf-8")
    try:
        data = yaml.load(text, Loader=StrictSafeLoader)  # a SafeLoader subclass: no Python objects
    except yaml.MarkedYAMLError as e:
        mark = e.problem_mark or e.context_mark
        line = f":{mark.line + 1}" if mark is not None else ""
        raise ZooConfigError(f"{os.fspath(path)}{line}: malformed YAML: {e.problem or e}") from e
    except yaml.YAMLError as e:
        raise ZooConfigError(f"{os.fspath(path)}: malformed YAML: {e}") from e
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise ZooConfigError(f"{os.fspath(path)}: expected a mapping of env ids to entries, got {type(data).__name__}")
    lines = _key_lines(text)
    for entry, value in data.items():
        if not isinstance(value, dict):
            where = _where(path, str(entry), None, lines.get((str(entry), None)))
            raise ZooConfigError(f"{where}: expected a mapping of hyperparameters, got {value!r}")
    return data


def _number_like(value: str) -> bool:
    try:
        float(value)
    except ValueError:
        return False
    return True


def _numeric_parameter(param: inspect.Parameter) -> bool:
    """Whether a constructor parameter takes a number and never a string (from its annotation, else its default)."""
    annotation = param.annotation
    if annotation is inspect.Parameter.empty:
        default = param.default
        return isinstance(default, (int, float)) and not isinstance(default, bool)
    text = annotation if isinstance(annotation, str) else getattr(annotation, "__name__", str(annotation))
    kinds = {part.strip() for part in text.split("|")}
    return "str" not in kinds and bool(kinds & {"int", "float"})


def validate_entry(
    algo: str,
    entry: str,
    hyperparams: Mapping[str, Any],
    path: str | os.PathLike[str],
    lines: Mapping[tuple[str, str | None], int] | None = None,
    require: Iterable[str] = ("n_timesteps", "policy"),
) -> None:
    """
    Check one entry of a zoo YAML file for ``algo`` before rl-zoo3 sees it.

    :param algo: zoo algorithm name
    :param entry: the entry's name (an env id, ``default`` or ``atari``)
    :param hyperparams: the entry (merge keys resolved)
    :param path: the file, for messages
    :param lines: line numbers of the keys, for messages
    :param require: keys that must be present
    :raises ZooConfigError: naming the file, the entry and the key
    """
    lines = lines or {}
    accepted = accepted_keys(algo)
    params = algo_parameters(algo)

    def fail(key: str | None, message: str) -> None:
        raise ZooConfigError(f"{_where(path, entry, key, lines.get((entry, key)) or lines.get((entry, None)))}: {message}")

    for key in require:
        if key not in hyperparams:
            fail(None, f"missing the required key {key!r}")
    for key, value in hyperparams.items():
        if not isinstance(key, str):
            fail(str(key), "keys must be strings")
        if key in RESERVED_KEYS:
            fail(key, f"is set by the zoo's command line ({RESERVED_KEYS[key]}), not by the YAML file")
        if key not in accepted:
            close = difflib.get_close_matches(key, sorted(accepted), n=1)
            suggestion = f" (did you mean {close[0]!r}?)" if close else ""
            fail(key, f"unknown key for {algo}{suggestion}; accepted: {', '.join(sorted(accepted))}")
        if key in EVALUATED_KEYS and isinstance(value, str):
            try:
                ast.parse(value.strip(), mode="eval")
            except SyntaxError as e:
                fail(key, f"is evaluated as Python by rl-zoo3 but is not a valid expression: {e.msg}: {value!r}")
        if key == "n_timesteps" and (isinstance(value, bool) or not isinstance(value, (int, float)) or value <= 0):
            hint = " (a bare 1e6 is a string in YAML: write !!float 1e6)" if isinstance(value, str) else ""
            fail(key, f"must be a positive number, got {value!r}{hint}")
        if key == "n_envs" and (isinstance(value, bool) or not isinstance(value, int) or value < 1):
            fail(key, f"must be a positive integer, got {value!r}")
        if key == "env_kwargs" and not isinstance(value, dict):
            fail(key, f"must be a mapping, got {value!r}")
        if key in params and isinstance(value, str) and _numeric_parameter(params[key]):
            schedule = key in SCHEDULE_KEYS and value.startswith("lin_") and _number_like(value[4:])
            if not schedule:
                hint = " (a bare 1e-3 is a string in YAML: write !!float 1e-3)" if _number_like(value) else ""
                fail(key, f"must be a number, got the string {value!r}{hint}")


def validate_hyperparams_file(path: str | os.PathLike[str], algo: str) -> dict[str, dict[str, Any]]:
    """
    Read a zoo YAML file safely and validate every entry against ``algo``'s accepted keys.

    :param path: the YAML file
    :param algo: zoo algorithm name
    :return: the entries
    :raises ZooConfigError: naming the file, the entry and the key
    """
    entries = load_hyperparams_file(path)
    lines = _key_lines(Path(path).read_text(encoding="utf-8"))
    for entry, hyperparams in entries.items():
        validate_entry(algo, str(entry), hyperparams, path, lines)
    return entries


def validate_override_keys(algo: str, keys: Iterable[str], source: str = "command line -params") -> None:
    """
    :param algo: zoo algorithm name
    :param keys: hyperparameter names given on the command line
    :param source: what to call them in the message
    :raises ZooConfigError: on an unknown or reserved key
    """
    accepted = accepted_keys(algo)
    for key in keys:
        if key in RESERVED_KEYS:
            raise ZooConfigError(f"{source}: key {key!r} is set by its own option ({RESERVED_KEYS[key]})")
        if key not in accepted:
            close = difflib.get_close_matches(key, sorted(accepted), n=1)
            suggestion = f" (did you mean {close[0]!r}?)" if close else ""
            raise ZooConfigError(f"{source}: unknown key {key!r} for {algo}{suggestion}")


# --------------------------------------------------------------------------------------------------------------
# Saved runs read back safely (config.yml, args.yml)
# --------------------------------------------------------------------------------------------------------------


class UnresolvedPythonTag:
    """
    A ``!!python/...`` node of a saved run file, kept as data and never resolved (nothing is imported or called).

    :param tag: the YAML tag
    :param value: the node's plain content
    """

    def __init__(self, tag: str, value: Any) -> None:
        self.tag = tag
        self.value = value

    def __repr__(self) -> str:
        return f"UnresolvedPythonTag({self.tag!r})"


class RunConfigLoader(yaml.SafeLoader):
    """
    Safe loader for the ``config.yml`` and ``args.yml`` rl-zoo3 saves beside a run: the OrderedDict it dumps
    becomes a plain dict; any other ``!!python/`` tag becomes an :class:`UnresolvedPythonTag`.
    """


def _construct_ordered_dict(loader: yaml.SafeLoader, node: yaml.Node) -> dict[Any, Any]:
    # yaml.dump(OrderedDict) writes `!!python/object/apply:collections.OrderedDict [[[key, value], ...]]`
    if not isinstance(node, yaml.SequenceNode) or len(node.value) != 1:
        return {"__unresolved__": UnresolvedPythonTag(node.tag, None)}
    pairs = loader.construct_sequence(node.value[0], deep=True)
    return {pair[0]: pair[1] for pair in pairs}


def _construct_unresolved(loader: yaml.SafeLoader, suffix: str, node: yaml.Node) -> UnresolvedPythonTag:
    value: Any
    if isinstance(node, yaml.ScalarNode):
        value = loader.construct_scalar(node)
    elif isinstance(node, yaml.SequenceNode):
        value = loader.construct_sequence(node, deep=True)
    else:
        assert isinstance(node, yaml.MappingNode)
        value = yaml.SafeLoader.construct_mapping(loader, node, deep=True)
    return UnresolvedPythonTag("tag:yaml.org,2002:python/" + suffix, value)


RunConfigLoader.add_constructor("tag:yaml.org,2002:python/object/apply:collections.OrderedDict", _construct_ordered_dict)
RunConfigLoader.add_multi_constructor("tag:yaml.org,2002:python/", _construct_unresolved)


def load_run_yaml(path: str | os.PathLike[str]) -> Any:
    """
    Read a YAML file rl-zoo3 saved beside a run (``config.yml``, ``args.yml``) without executing anything.

    :param path: the file
    :return: its content, with rl-zoo3's OrderedDict as a dict and other Python objects as
        :class:`UnresolvedPythonTag`
    """
    with open(path, encoding="utf-8") as f:
        try:
            return yaml.load(f, Loader=RunConfigLoader)  # a SafeLoader subclass: no Python objects
        except yaml.YAMLError as e:
            raise ZooConfigError(f"{os.fspath(path)}: malformed YAML: {e}") from e


def _literal(node: ast.expr, text: str) -> Any:
    """Value of a literal expression; ``dict(a=1)`` calls are allowed too. Anything else raises ValueError."""
    if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id == "dict" and not node.args:
        if any(kw.arg is None for kw in node.keywords):
            raise ValueError(f"not a literal: {text!r}")
        return {kw.arg: _literal(kw.value, text) for kw in node.keywords}
    if isinstance(node, ast.Dict):
        if any(k is None for k in node.keys):
            raise ValueError(f"not a literal: {text!r}")
        return {_literal(k, text): _literal(v, text) for k, v in zip(node.keys, node.values, strict=True) if k is not None}
    if isinstance(node, (ast.List, ast.Tuple)):
        items = [_literal(e, text) for e in node.elts]
        return items if isinstance(node, ast.List) else tuple(items)
    try:
        return ast.literal_eval(node)
    except ValueError as e:
        raise ValueError(f"not a literal: {text!r}") from e


def literal_value(text: str) -> Any:
    """
    Parse a Python literal (numbers, strings, booleans, None, lists, tuples, dicts and ``dict(key=literal)``)
    without evaluating code: the safe counterpart of the ``eval`` rl-zoo3 applies to ``normalize`` strings and
    command-line ``key:value`` pairs.

    :param text: the expression
    :return: its value
    :raises ValueError: if the expression is not such a literal
    """
    try:
        tree = ast.parse(text.strip(), mode="eval")
    except SyntaxError as e:
        raise ValueError(f"not a literal: {text!r}") from e
    return _literal(tree.body, text)


def saved_hyperparams(
    stats_path: str, norm_reward: bool = False, test_mode: bool = False, trust_config: bool = False
) -> tuple[dict[str, Any], str | None]:
    """
    Safe counterpart of ``rl_zoo3.utils.get_saved_hyperparams``: read a run's ``config.yml`` with
    :class:`RunConfigLoader` and its ``normalize`` string with :func:`literal_value` instead of ``eval``.

    :param stats_path: the run's ``<env>`` sub-folder (where ``config.yml`` and ``vecnormalize.pkl`` are)
    :param norm_reward: keep reward normalization when testing
    :param test_mode: whether the environment is for testing (then ``norm_reward`` applies)
    :param trust_config: allow the wrappers the config names (``env_wrapper``, ``vec_env_wrapper``), which rl-zoo3
        imports and calls; without it such a config is refused. ``callback`` is dropped (not needed to act).
    :return: the hyperparameters with ``normalize`` and ``normalize_kwargs`` filled in, and the stats path
        (None when the folder does not exist)
    :raises ZooConfigError: on a config that names code to import without ``trust_config``
    """
    hyperparams: dict[str, Any] = {}
    if not os.path.isdir(stats_path):
        return hyperparams, None
    config_file = os.path.join(stats_path, "config.yml")
    if os.path.isfile(config_file):
        loaded = load_run_yaml(config_file)
        if not isinstance(loaded, dict):
            raise ZooConfigError(f"{config_file}: expected a mapping, got {type(loaded).__name__}")
        hyperparams = loaded
        hyperparams.pop("callback", None)  # training callbacks: never imported to act
        named = {key: hyperparams[key] for key in ("env_wrapper", "vec_env_wrapper") if hyperparams.get(key)}
        if named and not trust_config:
            raise ZooConfigError(
                f"{config_file} names {named}: Python code that would be imported and run to build the env; "
                "pass --trust-config if you trust this run folder"
            )
        hyperparams["normalize"] = hyperparams.get("normalize", False)
    else:
        hyperparams["normalize"] = os.path.isfile(os.path.join(stats_path, "obs_rms.pkl"))
    normalize = hyperparams["normalize"]
    if normalize:
        if isinstance(normalize, str):
            try:
                normalize_kwargs = literal_value(normalize)
            except ValueError as e:
                raise ZooConfigError(f"{config_file}: key 'normalize': {e}") from e
            if test_mode:
                normalize_kwargs["norm_reward"] = norm_reward
        elif isinstance(normalize, dict):
            normalize_kwargs = normalize
        else:
            normalize_kwargs = {"norm_obs": normalize, "norm_reward": norm_reward}
        hyperparams["normalize_kwargs"] = normalize_kwargs
    for key in ("env_wrapper", "vec_env_wrapper", "frame_stack", "normalize", "normalize_kwargs"):
        if _has_unresolved(hyperparams.get(key)):
            raise ZooConfigError(f"{config_file}: key {key!r} holds a Python object that sb3-gae does not load back")
    return hyperparams, stats_path


def _has_unresolved(value: Any) -> bool:
    if isinstance(value, UnresolvedPythonTag):
        return True
    if isinstance(value, dict):
        return any(_has_unresolved(v) for v in value.values())
    if isinstance(value, (list, tuple)):
        return any(_has_unresolved(v) for v in value)
    return False


def saved_env_kwargs(stats_path: str, hyperparams: dict[str, Any]) -> dict[str, Any]:
    """
    The env keyword arguments a run was trained with: the config's ``env_kwargs``, replaced by the command line's
    ``--env-kwargs`` saved in ``args.yml`` (rl-zoo3's rule). Removes ``env_kwargs`` from ``hyperparams``.

    :param stats_path: the run's ``<env>`` sub-folder
    :param hyperparams: from :func:`saved_hyperparams`
    :return: the keyword arguments
    """
    env_kwargs: dict[str, Any] = dict(hyperparams.pop("env_kwargs", None) or {})
    args_path = os.path.join(stats_path, "args.yml")
    if os.path.isfile(args_path):
        loaded_args = load_run_yaml(args_path)
        if isinstance(loaded_args, dict) and loaded_args.get("env_kwargs") is not None:
            env_kwargs = dict(loaded_args["env_kwargs"])
    if _has_unresolved(env_kwargs):
        raise ZooConfigError(f"{stats_path}: env_kwargs hold a Python object that sb3-gae does not load back")
    return env_kwargs


def load_trained_agent(
    algo: str,
    env_id: str,
    folder: str,
    exp_id: int = 0,
    load_best: bool = False,
    load_checkpoint: int | None = None,
    load_last_checkpoint: bool = False,
    n_envs: int = 1,
    seed: int = 0,
    norm_reward: bool = False,
    env_kwargs: dict[str, Any] | None = None,
    render_mode: str | None = None,
    log_dir: str | None = None,
    device: str = "auto",
    trust_config: bool = False,
) -> tuple[BaseAlgorithm, VecEnv, str, str]:
    """
    Load a model trained by ``sb3-gae train`` (or rl-zoo3's train) with its test environment: rl-zoo3's
    ``get_model_path`` and ``create_test_env``, with the run's saved configuration read by
    :func:`saved_hyperparams` (safe) instead of rl-zoo3's ``yaml.UnsafeLoader``.

    :param algo: zoo algorithm name
    :param env_id: Gymnasium id
    :param folder: the log folder given to ``train -f``
    :param exp_id: run number (0: latest, -1: no run sub-folder)
    :param load_best: load ``best_model.zip`` (saved by the evaluation callback)
    :param load_checkpoint: load the checkpoint of this many steps
    :param load_last_checkpoint: load the latest checkpoint
    :param n_envs: number of test environments
    :param seed: seed of the test environments and the model
    :param norm_reward: keep VecNormalize's reward normalization
    :param env_kwargs: env keyword arguments that override the saved ones
    :param render_mode: ``"rgb_array"``, ``"human"`` or None
    :param log_dir: where a Monitor writes the test episodes (None: nowhere)
    :param device: torch device of the model
    :param trust_config: let the run's ``config.yml`` name env wrappers to import (see :func:`saved_hyperparams`)
    :return: model, test environment, name prefix (for videos), run folder

    A checkpoint (``load_checkpoint``, ``load_last_checkpoint``) is loaded with the VecNormalize statistics saved
    with it (``rl_model_vecnormalize_<steps>_steps.pkl``), not with those of the end of the run.
    """
    from huggingface_sb3 import EnvironmentName
    from rl_zoo3.exp_manager import ExperimentManager
    from rl_zoo3.utils import ALGOS, create_test_env, get_model_path

    register()
    env_name = EnvironmentName(env_id)
    name_prefix, model_path, log_path = get_model_path(
        exp_id,
        folder,
        algo,
        env_name,
        load_best,
        None if load_checkpoint is None else str(load_checkpoint),  # rl-zoo3 puts it in a file name
        load_last_checkpoint,
    )
    stats_path = os.path.join(log_path, env_name)
    hyperparams, maybe_stats_path = saved_hyperparams(
        stats_path, norm_reward=norm_reward, test_mode=True, trust_config=trust_config
    )
    kwargs = saved_env_kwargs(stats_path, hyperparams)
    kwargs.update(env_kwargs or {})
    if render_mode is not None:
        kwargs["render_mode"] = render_mode
    checkpoint_stats = re.sub(r"rl_model_(\d+)_steps\.zip$", r"rl_model_vecnormalize_\1_steps.pkl", model_path)
    with tempfile.TemporaryDirectory() as tmp:
        if hyperparams.get("normalize") and checkpoint_stats != model_path and os.path.isfile(checkpoint_stats):
            shutil.copy(checkpoint_stats, os.path.join(tmp, "vecnormalize.pkl"))  # rl-zoo3 reads that name
            maybe_stats_path = tmp
        env = create_test_env(
            env_name.gym_id,
            n_envs=n_envs,
            stats_path=maybe_stats_path,
            seed=seed,
            log_dir=log_dir,
            should_render=False,  # render_mode is set above when wanted
            hyperparams=hyperparams,
            env_kwargs=kwargs,
            vec_env_cls=ExperimentManager.default_vec_env_cls,
        )
    # rl-zoo3's enjoy does the same: schedules are not needed to act, and old pickles may not load
    custom_objects = {"learning_rate": 0.0, "lr_schedule": lambda _: 0.0, "clip_range": lambda _: 0.0}
    load_kwargs: dict[str, Any] = {"seed": seed}
    if "buffer_size" in algo_parameters(algo):
        load_kwargs["buffer_size"] = 1  # off-policy: no replay memory needed to act
    model = ALGOS[algo].load(model_path, env=env, custom_objects=custom_objects, device=device, **load_kwargs)
    return model, env, name_prefix, log_path


# --------------------------------------------------------------------------------------------------------------
# Learning curves
# --------------------------------------------------------------------------------------------------------------


def run_folders(folder: str, algo: str, env_id: str) -> list[str]:
    """
    :param folder: the log folder given to ``train -f``
    :param algo: zoo algorithm name
    :param env_id: Gymnasium id
    :return: the run folders ``<folder>/<algo>/<env>_<n>[_uuid]``, oldest first
    """
    from huggingface_sb3 import EnvironmentName

    pattern = re.compile(rf"^{re.escape(str(EnvironmentName(env_id)))}_\d+(_.*)?$")
    candidates = glob.glob(os.path.join(folder, algo, "*"))
    runs = [path for path in candidates if os.path.isdir(path) and pattern.match(os.path.basename(path))]
    return sorted(runs, key=os.path.getmtime)


def plot_runs(
    folder: str,
    algos: list[str],
    envs: list[str],
    output: str,
    x_axis: str = "steps",
    y_axis: str = "reward",
    episode_window: int = 100,
    max_timesteps: int | None = None,
    figsize: tuple[float, float] = (6.4, 4.8),
    fontsize: int = 12,
) -> list[str]:
    """
    Learning curves of zoo runs to an image file, one row per env: training episodes (the Monitor files, read
    with SB3's ``load_results``/``ts2xy``/``window_func`` exactly as ``rl_zoo3.plots.plot_train`` does) and, where
    the run has one, the evaluations (``evaluations.npz``, mean ± std over evaluation episodes, as
    ``rl_zoo3.plots.all_plots`` reads it). A run shorter than the window is smoothed over all its episodes.

    :param folder: the log folder given to ``train -f``
    :param algos: zoo algorithm names
    :param envs: Gymnasium ids
    :param output: image path (``.png``, or any format matplotlib writes)
    :param x_axis: ``steps``, ``episodes`` or ``time`` (training curves; evaluations are always against steps)
    :param y_axis: ``reward``, ``length`` or ``success``
    :param episode_window: rolling window of the training curves, in episodes
    :param max_timesteps: cut the curves there
    :param figsize: size of one row, inches
    :param fontsize: font size of titles and labels
    :return: the run folders drawn
    :raises FileNotFoundError: when no run folder matches
    """
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib import pyplot as plt
    from stable_baselines3.common.monitor import LoadMonitorResultsError, load_results
    from stable_baselines3.common.results_plotter import X_EPISODES, X_TIMESTEPS, X_WALLTIME, ts2xy, window_func

    x_key = {"steps": X_TIMESTEPS, "episodes": X_EPISODES, "time": X_WALLTIME}[x_axis]
    x_label = {"steps": "Timesteps", "episodes": "Episodes", "time": "Walltime (hours)"}[x_axis]
    y_key = {"success": "is_success", "reward": "r", "length": "l"}[y_axis]
    y_label = {"success": "success rate", "reward": "episodic return", "length": "episode length"}[y_axis]

    drawn: list[str] = []
    fig, axes = plt.subplots(len(envs), 2, figsize=(2 * figsize[0], figsize[1] * len(envs)), squeeze=False)
    for row, env_id in enumerate(envs):
        train_ax, eval_ax = axes[row]
        train_ax.set_title(f"{env_id}: training {y_label}", fontsize=fontsize)
        train_ax.set_xlabel(x_label, fontsize=fontsize)
        eval_ax.set_title(f"{env_id}: evaluation return", fontsize=fontsize)
        eval_ax.set_xlabel("Timesteps", fontsize=fontsize)
        for algo in algos:
            for run in run_folders(folder, algo, env_id):
                label = f"{algo}/{os.path.basename(run)}"
                try:
                    frame = load_results(run)
                except LoadMonitorResultsError:
                    frame = None
                if frame is not None and len(frame) > 0 and y_key in frame:
                    if max_timesteps is not None:
                        frame = frame[frame.l.cumsum() <= max_timesteps]
                    x, _ = ts2xy(frame, x_key)
                    y = np.asarray(frame[y_key], dtype=float)
                    window = max(1, min(episode_window, len(x)))
                    if len(x) > 0:
                        x_smooth, y_smooth = window_func(x, y, window, np.mean)
                        train_ax.plot(x_smooth, y_smooth, linewidth=2, label=label)
                        drawn.append(run)
                evaluations = os.path.join(run, "evaluations.npz")
                if os.path.isfile(evaluations):
                    with np.load(evaluations) as data:
                        steps, results = data["timesteps"], data["results"]
                    if max_timesteps is not None:
                        keep = steps <= max_timesteps
                        steps, results = steps[keep], results[keep]
                    if len(steps) > 0:
                        mean, std = results.mean(axis=1), results.std(axis=1)
                        (line,) = eval_ax.plot(steps, mean, marker="o", linewidth=2, label=label)
                        eval_ax.fill_between(steps, mean - std, mean + std, alpha=0.2, color=line.get_color())
                        if run not in drawn:
                            drawn.append(run)
        for ax in (train_ax, eval_ax):
            if ax.get_legend_handles_labels()[0]:
                ax.legend(fontsize=fontsize * 0.7)
            ax.grid(alpha=0.3)
    if not drawn:
        plt.close(fig)
        raise FileNotFoundError(f"no run with Monitor files or evaluations.npz under {folder} for {algos} on {envs}")
    fig.tight_layout()
    out_dir = os.path.dirname(os.path.abspath(output))
    os.makedirs(out_dir, exist_ok=True)
    fig.savefig(output)
    plt.close(fig)
    return drawn
