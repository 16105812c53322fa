"""Issue 15: the gae_trpo entries of Gymnasium's MuJoCo -v5 tasks share one recipe, the ablation's measured variant."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import pytest
import torch as th
import yaml

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
from sweep_grid import cells, load_grid, zoo_entry
from test_ablation_grid import action_dims
from test_ablation_grid import zoo as entry

from sb3_gae import GAETRPO
from sb3_gae.zoo import hyperparams_dir

ROOT = Path(__file__).resolve().parents[1]
#: the -v5 entries that keep the recipe; Hopper-v5 and Walker2d-v5 join them until their searches are done
RECIPE_ENVS = ["InvertedPendulum-v5", "Hopper-v5", "Walker2d-v5", "HalfCheetah-v5", "Ant-v5", "Humanoid-v5"]
ABLATED = "critic: trust region eps=0.2"


def build(env: str, conf: Path, folder: Path) -> GAETRPO:
    from sb3_gae.checkpoints import ResumableExperimentManager
    from sb3_gae.zoo import register

    register()
    manager = ResumableExperimentManager(argparse.Namespace(), "gae_trpo", env, str(folder), eval_freq=-1,
                                         config=str(conf), verbose=0, seed=3)  # fmt: skip
    model, _ = manager.setup_experiment()
    return model


@pytest.mark.parametrize("env", RECIPE_ENVS)
def test_entry_is_the_zoo_trpo_settings_with_the_trust_region_critic(env):
    """Batch, λ, CG and the policy step are the zoo TRPO entry's (δ and damping × the action dimensions: GAETRPO
    bounds the summed KL, sb3-contrib's TRPO the mean), the critic one Eq. 26 step at ε = 0.2 toward λ_v = λ."""
    gae, trpo, d = entry("gae_trpo", env), entry("trpo", env), action_dims(env)
    assert d == {"InvertedPendulum-v5": 1, "Hopper-v5": 3, "Walker2d-v5": 6, "HalfCheetah-v5": 6, "Ant-v5": 8,
                 "Humanoid-v5": 17}[env]  # fmt: skip
    for key in ("normalize", "n_envs", "n_steps", "gamma", "gae_lambda", "cg_max_steps", "n_timesteps"):
        assert gae[key] == trpo[key], key
    assert gae["vf_lambda"] == trpo["gae_lambda"]
    assert gae["target_kl"] == pytest.approx(trpo.get("target_kl", 0.01) * d)
    assert gae["cg_damping"] == pytest.approx(trpo["cg_damping"] * d)
    assert gae["vf_target_kl"] == 0.2 and gae.get("vf_optimizer", "trust_region") == "trust_region"
    assert "vf_steps" not in gae and "n_critic_updates" not in gae


@pytest.mark.parametrize("env", ["Hopper-v5", "Walker2d-v5"])
def test_entry_builds_the_ablation_variant_it_comes_from(env, tmp_path):
    """The zoo entry and the ablation cell it was drawn from build the same model: every hyperparameter, the same
    network and, from one seed, the same initial weights."""
    grid = load_grid(str(ROOT / "benchmarks" / "grids" / "mujoco_ablation.yml"))
    (cell,) = [c for c in cells(grid) if c.label == ABLATED and c.env == env and c.seed == 0]
    conf = tmp_path / "ablation.yml"
    conf.write_text(yaml.safe_dump({env: zoo_entry(cell)}))
    models = [build(env, conf, tmp_path / "a"), build(env, hyperparams_dir() / "gae_trpo.yml", tmp_path / "b")]
    try:
        ablated, zoo = models
        for key in ("n_steps", "n_envs", "gamma", "gae_lambda", "vf_lambda", "target_kl", "cg_damping", "cg_max_steps",
                    "vf_optimizer", "vf_target_kl", "vf_steps", "sub_sampling_factor", "normalize_advantage"):  # fmt: skip
            assert getattr(zoo, key) == getattr(ablated, key), key
        assert type(zoo.env).__name__ == type(ablated.env).__name__ and zoo.env.norm_reward == ablated.env.norm_reward
        hidden = [type(m) for m in zoo.policy.mlp_extractor.policy_net]
        assert hidden == [th.nn.Linear, th.nn.Tanh, th.nn.Linear, th.nn.Tanh]
        state_a, state_b = ablated.policy.state_dict(), zoo.policy.state_dict()
        assert state_a.keys() == state_b.keys()
        for name in state_a:
            assert th.equal(state_a[name], state_b[name]), name
    finally:
        for model in models:
            model.env.close()
