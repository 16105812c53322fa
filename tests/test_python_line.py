"""
The recipe from Python: :func:`sb3_gae.zoo.make_model` builds what ``sb3-gae train`` builds (one source: the YAML
entry, read by the command's manager), and a model's VecNormalize statistics travel in its zip
(:class:`sb3_gae.common.vec_normalize_zip.VecNormalizeInZip`).
"""

from __future__ import annotations

import ast
import gc
import os
import zipfile
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import torch as th
import yaml
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import VecNormalize

from sb3_gae import GAETRPO
from sb3_gae.zoo.manager import ZooExperimentManager

ROOT = Path(__file__).resolve().parents[1]
HUMANOID = "GaeHumanoid-v0"


def yaml_entry(env_id: str) -> dict[str, Any]:
    """The env's entry, read here with yaml.safe_load (merge keys resolved), independently of the package."""
    with open(ROOT / "zoo_hyperparams" / "gae_trpo.yml", encoding="utf-8") as file:
        return yaml.safe_load(file)[env_id]


def recipe_view(model: GAETRPO) -> dict[str, Any]:
    """What a recipe decides about a model: its hyperparameters, its env's wrappers and normalisation, its weights."""
    env = model.get_env()
    assert env is not None
    vec_normalize = model.get_vec_normalize_env()
    wrappers = []
    venv: Any = env
    while venv is not None:
        wrappers.append(type(venv).__name__)
        venv = getattr(venv, "venv", None)
    names = ("n_envs", "n_steps", "gamma", "gae_lambda", "vf_lambda", "target_kl", "vf_target_kl", "seed")
    view: dict[str, Any] = {name: getattr(model, name) for name in names}
    view["curvature_sub_sampling_factor"] = model.curvature_sub_sampling_factor
    view["collection_threads"] = model.collection_threads
    view["policy_kwargs"] = dict(model.policy_kwargs)
    view["log_std"] = model.policy.log_std.detach().clone()
    view["wrappers"] = wrappers
    view["vec_normalize"] = None
    if vec_normalize is not None:
        view["vec_normalize"] = (vec_normalize.norm_obs, vec_normalize.norm_reward, vec_normalize.gamma)
    view["weights"] = th.nn.utils.parameters_to_vector(model.policy.parameters()).detach().clone()
    return view


def cli_model(monkeypatch: pytest.MonkeyPatch, tmp_path: Path, argv: list[str]) -> tuple[ZooExperimentManager, GAETRPO]:
    """The manager and model ``sb3-gae train ARGV`` builds (its learning and saving skipped)."""
    from sb3_gae.zoo.commands import train

    built: list[tuple[ZooExperimentManager, GAETRPO]] = []

    class Capture(ZooExperimentManager):
        def setup_experiment(self) -> Any:
            result = super().setup_experiment()
            built.append((self, result[0]))
            return result

        def learn(self, model: Any) -> None:
            model.env.close()

        def save_trained_model(self, model: Any) -> None:
            pass

    monkeypatch.setattr(train, "ZooExperimentManager", Capture)
    assert train.main([*argv, "-f", str(tmp_path / "logs"), "--eval-freq", "-1"]) == 0
    (found,) = built
    return found


def test_make_model_is_the_yaml_entry_and_the_command(monkeypatch, tmp_path):
    from sb3_gae.zoo import make_model, recipe_timesteps

    monkeypatch.chdir(tmp_path)  # nothing may be written in the working folder
    model = make_model(HUMANOID, seed=0, physics_helper="off", verbose=0)
    assert os.listdir(tmp_path) == []
    view = recipe_view(model)
    model.env.close()

    entry = yaml_entry(HUMANOID)
    normalize = ast.literal_eval(entry["normalize"])
    log_std_init = ast.literal_eval(
        entry["policy_kwargs"].removeprefix("dict(").removesuffix(")").replace("log_std_init=", "")
    )
    assert (view["n_envs"], view["n_steps"]) == (entry["n_envs"], entry["n_steps"]) == (32, 512)
    for name in ("gamma", "gae_lambda", "vf_lambda", "target_kl", "vf_target_kl", "curvature_sub_sampling_factor"):
        assert view[name] == entry[name], name
    assert view["policy_kwargs"]["log_std_init"] == log_std_init == -0.5
    assert th.equal(view["log_std"], th.full_like(view["log_std"], -0.5))
    assert view["wrappers"] == ["VecNormalize", "VecMonitor", "GaeSB3VecEnv"]
    assert view["vec_normalize"] == (normalize["norm_obs"], normalize["norm_reward"], entry["gamma"]) == (True, False, 0.99)
    assert recipe_timesteps(HUMANOID) == int(entry["n_timesteps"]) == 15_000_000

    argv = ["--algo", "gae_trpo", "--env", HUMANOID, "--seed", "0", "--physics-helper", "off"]
    manager, command_model = cli_model(monkeypatch, tmp_path / "cli", argv)
    command_view = recipe_view(command_model)
    assert manager.n_timesteps == recipe_timesteps(HUMANOID)
    for name, value in view.items():
        if isinstance(value, th.Tensor):
            assert th.equal(value, command_view[name]), name  # the same seed: the same initial weights
        else:
            assert value == command_view[name], name


def test_make_model_other_entries_and_bad_input(tmp_path):
    from sb3_gae.zoo import make_model, recipe_timesteps

    tars = yaml_entry("GaeTARS-v0")
    assert recipe_timesteps("GaeTARS-v0") == int(tars["n_timesteps"])
    hopper = yaml_entry("Hopper-v5")
    model = make_model("Hopper-v5", seed=1, verbose=0, n_steps=128, log_folder=str(tmp_path / "logs"))
    assert (model.n_envs, model.n_steps, model.gae_lambda) == (hopper["n_envs"], 128, hopper["gae_lambda"])
    assert isinstance(model.get_env(), VecNormalize)
    assert (tmp_path / "logs" / "gae_trpo" / "Hopper-v5_1" / "Hopper-v5" / "config.yml").is_file()  # asked for
    model.env.close()
    with pytest.raises(
        ValueError, match=r"env_id: 'Hopper-v9' has no entry in .*gae_trpo\.yml; its entries are: .*GaeTARS-v0"
    ):
        make_model("Hopper-v9")
    with pytest.raises(ValueError, match="unknown key 'gae_lambd' for gae_trpo \\(did you mean 'gae_lambda'\\?\\)"):
        make_model(HUMANOID, gae_lambd=0.9)
    with pytest.raises(ValueError, match="physics_helper must be one of auto, on, off, got 'yes'"):
        make_model(HUMANOID, physics_helper="yes")


def test_make_model_helper_closes_with_the_env():
    """With the helper on, collection runs on one torch thread (as the command's); closing the env, or dropping it,
    stops the helper process."""
    from sb3_gae.zoo import make_model

    model = make_model(HUMANOID, seed=0, physics_helper="on", verbose=0, n_envs=2, n_steps=8)
    assert model.collection_threads == 1
    helper = model.env.unwrapped.vector_env.helper
    assert helper is not None and helper.pid is not None
    model.env.close()
    assert helper.pid is None

    model = make_model(HUMANOID, seed=0, physics_helper="on", verbose=0, n_envs=2, n_steps=8)
    helper = model.env.unwrapped.vector_env.helper
    del model
    gc.collect()  # the env's finalizer: the same one that runs at interpreter exit
    assert helper.pid is None


def test_auto_leaves_the_helper_off_where_the_trainers_fill_the_cores_and_says_so(monkeypatch, capsys):
    """``physics_helper="auto"`` (the default) is off when the cores are all taken by trainers (``SB3_GAE_TRAINERS``,
    as a sweep's workers set it), and stderr says why in the Python API's own words."""
    from sb3_gae.zoo import make_model
    from sb3_gae.zoo.physics_helper_option import TRAINERS_ENV

    monkeypatch.setenv(TRAINERS_ENV, "1000")  # more trainers than any machine has half-cores
    model = make_model(HUMANOID, seed=0, verbose=0, n_envs=2, n_steps=8)
    try:
        assert model.env.unwrapped.vector_env.helper is None
    finally:
        model.env.close()
    err = capsys.readouterr().err
    assert "sb3_gae.zoo.make_model: physics_helper=auto: off, 1000 trainers share the" in err
    assert "sb3-gae train" not in err


def _pendulum_model(normalize: bool) -> tuple[GAETRPO, Any, np.ndarray]:
    env = make_vec_env("Pendulum-v1", n_envs=2, seed=0)
    if normalize:
        env = VecNormalize(env, norm_reward=False)
    model = GAETRPO("MlpPolicy", env, n_steps=64, seed=0)
    model.learn(256)  # two iterations: the statistics move away from their start
    raw = np.random.default_rng(0).uniform(-1.0, 1.0, size=(7, 3)).astype(np.float32) * [1.0, 1.0, 8.0]
    return model, env, raw.astype(np.float32)


def test_vec_normalize_travels_in_the_zip(tmp_path):
    model, env, raw = _pendulum_model(normalize=True)
    expected, _ = model.predict(env.normalize_obs(raw), deterministic=True)
    assert np.array_equal(model.predict(env.normalize_obs(raw), deterministic=True)[0], expected)  # attached: no 2nd
    model.save(tmp_path / "pendulum")
    assert model.saved_vec_normalize is None  # the env holds them

    alone = GAETRPO.load(tmp_path / "pendulum")  # no env: predict normalises raw observations
    assert isinstance(alone.saved_vec_normalize, VecNormalize)
    np.testing.assert_array_equal(alone.predict(raw, deterministic=True)[0], expected)
    alone.save(tmp_path / "again")  # and saves them again
    np.testing.assert_array_equal(GAETRPO.load(tmp_path / "again").predict(raw, deterministic=True)[0], expected)

    wrapped = GAETRPO.load(tmp_path / "pendulum", env=make_vec_env("Pendulum-v1", n_envs=2, seed=1))
    stats = wrapped.get_vec_normalize_env()
    assert stats is not None and wrapped.saved_vec_normalize is None
    np.testing.assert_array_equal(stats.obs_rms.mean, env.obs_rms.mean)
    np.testing.assert_array_equal(stats.obs_rms.var, env.obs_rms.var)
    assert (stats.norm_obs, stats.norm_reward) == (True, False)
    np.testing.assert_array_equal(wrapped.predict(stats.normalize_obs(raw), deterministic=True)[0], expected)
    wrapped.learn(128, reset_num_timesteps=False)  # trains on the wrapped env

    own = VecNormalize(make_vec_env("Pendulum-v1", n_envs=2, seed=2), norm_reward=False)
    kept = GAETRPO.load(tmp_path / "pendulum", env=own)  # an env with its own VecNormalize: used as it is
    assert kept.get_vec_normalize_env() is own and kept.saved_vec_normalize is None

    later = GAETRPO.load(tmp_path / "pendulum")
    later.set_env(make_vec_env("Pendulum-v1", n_envs=2, seed=3))
    assert isinstance(later.get_env(), VecNormalize) and later.saved_vec_normalize is None


def test_without_vec_normalize_nothing_changes(tmp_path):
    model, _, raw = _pendulum_model(normalize=False)
    expected, _ = model.predict(raw, deterministic=True)
    model.save(tmp_path / "plain")
    with zipfile.ZipFile(tmp_path / "plain.zip") as archive:
        assert "saved_vec_normalize" not in archive.read("data").decode()
    loaded = GAETRPO.load(tmp_path / "plain")
    assert loaded.saved_vec_normalize is None
    np.testing.assert_array_equal(loaded.predict(raw, deterministic=True)[0], expected)
    with_env = GAETRPO.load(tmp_path / "plain", env=make_vec_env("Pendulum-v1", n_envs=2))
    assert with_env.get_vec_normalize_env() is None


def test_zoo_run_loads_through_its_statistics_file(monkeypatch, tmp_path):
    """A run of ``sb3-gae train`` loaded the zoo's way (its vecnormalize.pkl, the enjoy path) acts as its zip alone."""
    from sb3_gae.zoo.commands import train
    from sb3_gae.zoo.runs import load_trained_agent

    monkeypatch.chdir(tmp_path)
    argv = ["--env", "InvertedPendulum-v5", "-n", "256", "-params", "n_steps:64", "-f", "logs", "--eval-freq", "-1"]
    assert train.main([*argv, "--seed", "0", "--verbose", "0"]) == 0
    model, env, _, log_path = load_trained_agent("gae_trpo", "InvertedPendulum-v5", "logs", exp_id=0, seed=0)
    assert isinstance(env, VecNormalize) and model.saved_vec_normalize is None  # the file's statistics, once
    raw = np.random.default_rng(0).normal(size=(5, 4)).astype(np.float32)
    through_env, _ = model.predict(env.normalize_obs(raw), deterministic=True)
    alone = GAETRPO.load(Path(log_path) / "InvertedPendulum-v5.zip")
    assert alone.saved_vec_normalize is not None  # the zip holds the run's statistics too
    np.testing.assert_array_equal(alone.predict(raw, deterministic=True)[0], through_env)
    env.close()


def test_the_documented_snippet_is_the_benchmarks(monkeypatch):
    """docs/gae_trpo.md and the README show one snippet; benchmarks/python_line.py runs it with only the seed (and a
    budget it is given) changed, and its budget is the recipe's."""
    monkeypatch.syspath_prepend(str(ROOT / "benchmarks"))
    import python_line

    from sb3_gae.zoo import recipe_timesteps

    code = python_line.snippet()
    assert code == python_line.snippet(ROOT / "README.md")
    assert len(code.strip().splitlines()) <= 5 and "make_model" in code
    assert python_line.budget(code) == recipe_timesteps(HUMANOID)
    assert python_line.program(code, 0, recipe_timesteps(HUMANOID)) == code
    changed = python_line.program(code, 2, 20_000)
    assert changed == code.replace("seed=0", "seed=2").replace("15_000_000", "20000")
    command = python_line.train_command(1, Path("f"), None, [])
    assert command == ["sb3-gae", "train", "--algo", "gae_trpo", "--env", HUMANOID, "--seed", "1", "-f", "f"]
    # TARS: its id and its own budget in the same block
    tars = python_line.program(code, 1, recipe_timesteps("GaeTARS-v0"), "GaeTARS-v0")
    budget = f"{recipe_timesteps('GaeTARS-v0')}"
    assert tars == code.replace("seed=0", "seed=1").replace(HUMANOID, "GaeTARS-v0").replace("15_000_000", budget)


@pytest.mark.slow  # about a minute: two trainings of two iterations
def test_benchmark_runs_both_lines_alike(monkeypatch, tmp_path):
    """benchmarks/python_line.py at a tiny budget, both at once: the snippet and the command train the same policy
    (the same evaluation episodes), and a second call reuses the results."""
    monkeypatch.syspath_prepend(str(ROOT / "benchmarks"))
    import python_line

    argv = ["--steps", "20000", "--seeds", "0", "--episodes", "1", "--out", str(tmp_path), "--jobs", "2"]
    assert python_line.main(argv) == 0
    snippet = (tmp_path / "snippet_seed0.json").read_text()
    command = (tmp_path / "train_seed0.json").read_text()
    assert python_line.json.loads(snippet)["episodes"] == python_line.json.loads(command)["episodes"]
    assert python_line.main(argv) == 0  # skipped: nothing trained again
    assert (tmp_path / "snippet_seed0.json").read_text() == snippet
