"""
The zoo's recipe from Python: :func:`make_model` builds the model that ``sb3-gae train --algo gae_trpo --env ENV_ID``
trains, and :func:`recipe_timesteps` says its budget::

    from sb3_gae.zoo import make_model, recipe_timesteps

    model = make_model("GaeHumanoid-v0", seed=0)
    model.learn(recipe_timesteps("GaeHumanoid-v0"))
    model.save("humanoid")

There is one copy of the recipe: the env's entry in ``zoo_hyperparams/gae_trpo.yml``, read and turned into a model
by the command's own experiment manager (:class:`sb3_gae.zoo.manager.ZooExperimentManager`, rl-zoo3's
``setup_experiment``): the same hyperparameter preprocessing, the same env (the robots batched, ``VecNormalize``
where the entry normalises), the same ``--physics-helper auto`` rule and ``collection_threads``. What the command
adds around the model (its evaluation env, checkpoints, ``curve.jsonl``, the entry's ``callback``, the final save)
is the run's, not the model's, and is left out.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import os
import tempfile
import weakref
from typing import TYPE_CHECKING, Any

import numpy as np
from stable_baselines3.common.utils import set_random_seed

from sb3_gae.zoo import physics_helper_option
from sb3_gae.zoo.manager import ZooExperimentManager
from sb3_gae.zoo.registry import ALGO_NAME, hyperparams_file, register, validate_hyperparams_file, validate_override_keys

if TYPE_CHECKING:
    from stable_baselines3.common.vec_env import VecEnv

    from sb3_gae.gae_trpo import GAETRPO

__all__ = ["make_model", "recipe_timesteps"]


class _QuietManager(ZooExperimentManager):
    """The command's manager writing no file: no monitor file, no ``config.yml``/``args.yml``, no run folder."""

    def create_log_folder(self) -> None:
        pass

    def _save_config(self, saved_hyperparams: dict[str, Any]) -> None:
        pass

    def create_envs(self, n_envs: int, eval_env: bool = False, no_log: bool = False) -> VecEnv:
        return super().create_envs(n_envs, eval_env, no_log=True)


def recipe_entry(env_id: str) -> str:
    """
    The YAML file whose entry ``env_id`` is the recipe (``zoo_hyperparams/gae_trpo.yml``), validated as ``sb3-gae
    train`` validates it.

    :param env_id: a Gymnasium id with its own entry in the file (the ``default:`` entry is no recipe)
    :return: the file's path
    :raises ValueError: naming the file and the ids it has, when ``env_id`` has no entry
    """
    path = hyperparams_file(ALGO_NAME)
    if path is None:
        raise FileNotFoundError(f"sb3-gae's {ALGO_NAME}.yml is missing: reinstall the package")
    entries = validate_hyperparams_file(path, ALGO_NAME)
    if not isinstance(env_id, str) or env_id not in entries or env_id == "default":
        ids = ", ".join(str(entry) for entry in entries if entry != "default")
        raise ValueError(f"env_id: {env_id!r} has no entry in {path}; its entries are: {ids}")
    return str(path)


def _manager(env_id: str, seed: int, overrides: dict[str, Any], log_folder: str | None, **kwargs: Any) -> ZooExperimentManager:
    """The experiment manager ``sb3-gae train --algo gae_trpo --env ENV_ID --seed SEED -params ...`` builds."""
    config = recipe_entry(env_id)
    validate_override_keys(ALGO_NAME, overrides, source="make_model's keyword arguments")
    register()
    manager_class = ZooExperimentManager if log_folder is not None else _QuietManager
    tensorboard_log = kwargs.pop("tensorboard_log", "")
    args = argparse.Namespace(
        algo=ALGO_NAME,
        env=env_id,
        seed=seed,
        log_folder=log_folder,
        tensorboard_log=tensorboard_log,
        hyperparams=overrides or None,
        env_kwargs=None,
        eval_env_kwargs=None,
        vec_env="dummy",
        **kwargs,
    )
    return manager_class(
        args,
        ALGO_NAME,
        env_id,
        log_folder or tempfile.gettempdir(),  # _QuietManager writes nothing there
        tensorboard_log=tensorboard_log,
        eval_freq=-1,  # the command's evaluation env is the run's, never the model's
        save_freq=-1,
        hyperparams=dict(overrides) or None,
        seed=seed,
        config=config,
        vec_env_type="dummy",
        batched_envs=True,
        **kwargs,
    )


def recipe_timesteps(env_id: str) -> int:
    """
    The recipe's budget: the entry's ``n_timesteps``, the steps ``sb3-gae train`` runs (``model.learn(...)``'s).

    :param env_id: a Gymnasium id with an entry in ``zoo_hyperparams/gae_trpo.yml``
    :return: the number of timesteps
    :raises ValueError: when ``env_id`` has no entry
    """
    manager = _manager(env_id, seed=0, overrides={}, log_folder=None)
    with contextlib.redirect_stdout(io.StringIO()):  # rl-zoo3 prints the entry
        hyperparams, _ = manager.read_hyperparameters()
    return int(hyperparams["n_timesteps"])


def make_model(
    env_id: str,
    seed: int | None = None,
    *,
    physics_helper: str = "auto",
    log_folder: str | None = None,
    tensorboard_log: str = "",
    verbose: int = 1,
    device: str = "auto",
    **overrides: Any,
) -> GAETRPO:
    """
    The GAETRPO model ``sb3-gae train --algo gae_trpo --env ENV_ID --seed SEED`` builds, from the env's entry in
    ``zoo_hyperparams/gae_trpo.yml`` (the command's experiment manager builds it: see the module's docstring).
    Train it with ``model.learn(recipe_timesteps(env_id))``; ``model.save`` keeps its VecNormalize statistics in
    the zip (:mod:`sb3_gae.common.vec_normalize_zip`).

    The env's helper process (``physics_helper``) stops when the env is closed (``model.env.close()``), or
    when the env is garbage-collected or the interpreter exits; the two CPU slots it claims are given back then too.

    :param env_id: a Gymnasium id with its own entry in the YAML (``GaeHumanoid-v0``, ``GaeTARS-v0``, ``Hopper-v5``...)
    :param seed: the run's seed (``--seed``); None: a random one, drawn as ``sb3-gae train`` draws it (``model.seed``)
    :param physics_helper: ``--physics-helper``: ``auto`` (the command's default), ``on`` or ``off``
    :param log_folder: write the command's run folder there (``-f``: ``config.yml``, ``args.yml``, the monitor file);
        None (the default): write no file
    :param tensorboard_log: ``-tb`` (a folder; ``""``: no TensorBoard)
    :param verbose: ``--verbose`` (0 also silences the entry rl-zoo3 prints)
    :param device: ``--device``
    :param overrides: hyperparameters that replace the entry's (``-params``), e.g. ``n_envs=16``, ``gae_lambda=0.96``
    :return: the model, its env built, not trained
    :raises ValueError: on an env id with no entry, an unknown hyperparameter, or a bad ``physics_helper``
    """
    if physics_helper not in physics_helper_option.CHOICES:
        choices = ", ".join(physics_helper_option.CHOICES)
        raise ValueError(f"physics_helper must be one of {choices}, got {physics_helper!r}")
    if seed is None:
        seed = int(np.random.default_rng().integers(2**32 - 1))  # rl-zoo3's train draws one too
    set_random_seed(seed)  # as rl-zoo3's train, before its manager
    kwargs = {"tensorboard_log": tensorboard_log, "verbose": verbose, "device": device}
    stack = contextlib.ExitStack()  # the helper's CPU slots: held until the env is closed with _close
    try:
        helper = stack.enter_context(
            physics_helper_option.physics_helper(
                physics_helper, ALGO_NAME, env_id, batched=True, who="sb3_gae.zoo.make_model: physics_helper="
            )
        )
        manager = _manager(env_id, seed, overrides, log_folder, helper_process=helper, **kwargs)
        if log_folder is not None:
            os.makedirs(log_folder, exist_ok=True)
        quiet = contextlib.redirect_stdout(io.StringIO()) if verbose == 0 else contextlib.nullcontext()
        with quiet:
            result = manager.setup_experiment()
    except BaseException:
        stack.close()
        raise
    assert result is not None  # no -optimize
    model: GAETRPO = result[0]
    assert model.env is not None
    weakref.finalize(model.env, _close, model.env.unwrapped, stack)
    return model


def _close(venv: VecEnv, stack: contextlib.ExitStack) -> None:
    """Close the innermost env (its helper process) and give back the CPU slots."""
    try:
        venv.close()
    finally:
        stack.close()
