"""``GaeTARS-v0``: the GAE paper's TARS-like robot (§6.2, Figure 2), 21 state dimensions and 4 actuators."""

from __future__ import annotations

from .base import GaeLocomotionEnv

__all__ = ["GaeTARSEnv"]


class GaeTARSEnv(GaeLocomotionEnv):
    r"""
    ## Description
    The non-humanoid walking task of the GAE paper (Schulman et al., "High-Dimensional
    Continuous Control Using Generalized Advantage Estimation", arXiv:1506.02438, §6.2, Figure 2): "a model inspired by the
    'TARS' robot from the recent film *Interstellar* (2014)", here of our own design
    (``gae_envs/assets/gae_tars.xml``; the paper describes its model no further than 21 state dimensions
    and 4 actions).
    Four upright rectangular blocks (1.0 m tall, 0.16 m deep, 0.09 m wide, 2 kg each) stand side by
    side and hang through their centres on one shared horizontal axle (along y, 0.5 kg). The axle is the
    free-floating root; each block turns about it on its own hinge (±90°), driven by its own motor. The
    inner blocks hang at y = ±0.05 m, the outer ones at ±0.25 m: the stance is 0.59 m wide.
    Blocks touch the floor, not each other. With no action the robot stands on its four block ends.
    The goal is to move forward (along +x) as fast as possible, with little torque and gentle impacts
    of the block ends, without collapsing: the design gives no hint of a gait (the paper's policy
    learned "a fast hopping gait that uses the inner blocks for propulsion and the outer blocks for
    stability").

    ## Action Space
    ``Box(-1, 1, (4,), float32)``: the motor commands, multiplied by the gear (30 N m) to give the hinge
    torques. Values outside [-1, 1] are clipped (the actuators' control range).

    | Num | Actuator (hinge)    | Block position (y)  | Gear (N m) |
    |-----|---------------------|---------------------|------------|
    | 0   | hinge_outer_left    | +0.25 m             | 30         |
    | 1   | hinge_inner_left    | +0.05 m             | 30         |
    | 2   | hinge_inner_right   | −0.05 m             | 30         |
    | 3   | hinge_outer_right   | −0.25 m             | 30         |

    A positive torque turns the block about +y: its bottom end swings backward (−x), its top forward.

    ## Observation Space
    ``Box(-inf, inf, (21,), float64)``: the full MuJoCo state, ``qpos`` (11) then ``qvel`` (10), the 21
    state dimensions of the paper, the x-y position of the axle included. With
    ``exclude_current_positions_from_observation=True`` (Gymnasium's keyword for its MuJoCo tasks) the observation
    is the state without ``qpos[0:2]``, rows 2 onward of the table below; ``info["x_position"]`` stays.

    | Num   | Observation                                                | Unit  |
    |-------|------------------------------------------------------------|-------|
    | 0     | axle (root) x position                                     | m     |
    | 1     | axle y position                                            | m     |
    | 2     | axle z position (height; the fall criterion)               | m     |
    | 3-6   | axle orientation quaternion (w, x, y, z)                   |       |
    | 7-10  | hinge angles (block relative to the axle): outer left, inner left, inner right, outer right | rad |
    | 11-13 | axle linear velocity (x, y, z), world frame                | m/s   |
    | 14-16 | axle angular velocity (x, y, z), axle frame                | rad/s |
    | 17-20 | angular velocities of the hinges 7-10, in the same order   | rad/s |

    ## Rewards
    The humanoid's reward, with the blocks for the feet: ``reward`` is the exact sum of the four terms below, each
    in ``info``, which :func:`gae_envs.terms.compute_step` computes from the MJCF's sensors after every substep:

    - ``reward_forward = forward_reward_weight * x_velocity``, ``x_velocity`` the x velocity of the robot's
      centre of mass (``subtreelinvel`` of the axle) averaged over the substeps (m/s, positive forward).
    - ``reward_ctrl = -ctrl_cost_weight * ‖τ‖²``, τ the 4 hinge torques actually applied (N m).
    - ``reward_impact = -impact_cost_weight * e²``, ``e = max(0, ‖Σ_blocks f‖ − m g)``: the net contact force
      of the floor on the four blocks (normal and friction, N) in excess of the robot's weight
      m g = 83.4 N, e² averaged over the substeps.
    - ``reward_alive = alive_reward`` if the new state is not terminal, else 0.

    The paper uses the same four terms for both robots and gives no coefficients; the form of each term
    and every coefficient are ours, and the same as the humanoid's except the torque weight. The impact
    term is the humanoid's (see :class:`gae_envs.humanoid.GaeHumanoidEnv`): zero whenever the blocks carry
    the robot's weight however it is shared, large when the floor stops a fall or a hop, so hopping costs
    in proportion to how hard the robot lands. The first version's impact term, the squared contact force
    of each block, charged quiet standing ≈ 0.021 per step against an alive bonus of 0.05.

    Defaults: 1·v − 1e-6‖τ‖² − 1e-5 e² + 1.0. The alive bonus is 1.0 (was 0.05), as for the humanoid. In the
    reward audit (``benchmarks/results/reward_audit``) standing for a whole episode was worth 1.4 discounted
    (γ = 0.99) under the first version; under the new defaults it is worth 100 against 88 (random actions)
    and 28 (a scripted forward tip-over), and the audit's slow hand-made forward controller (0.08 m/s for
    1000 steps) 115. The torque weight 1e-6 is kept from the first version (full torque on all four blocks
    costs 0.0036 per step). ``info`` also holds ``cost``
    (= −reward, the paper's cost), ``x_velocity``, ``x_position`` (axle x), ``root_height`` and ``unstable``.

    ## Starting State
    The reference configuration is the standing pose of the MJCF: every block upright on its lower end,
    axle at (0, 0, 0.5) m, hinge angles 0, at rest. Uniform noise in [−reset_noise_scale,
    reset_noise_scale] is added to the axle's x-y position, each hinge angle and each velocity; the axle
    orientation is rotated by a rotation vector drawn from the same cube. The axle height is then set so
    that the lowest block end just touches the floor (:func:`gae_envs.terms.sample_reset_state`): no start
    has a block inside the floor (the first version's height noise did, costing up to 1.4 of impact on the
    first step). With zero action the robot keeps standing for the whole episode.

    ## Episode End
    ### Termination
    - the axle height ``qpos[2]`` falls below ``fall_threshold`` (our choice, 0.3 m: 60 % of the standing
      0.5 m; a robot lying flat has its axle at 0.08 m, one with its blocks splayed ±53° at 0.3 m), or
    - the step is unstable (``info["unstable"] = True``): a NaN or infinite action entry, a non-finite
      state, or a MuJoCo bad-qpos/qvel/qacc warning; the step returns the last finite observation, zero
      forward, impact and alive terms and the largest control cost an action in [-1, 1] can have.
    ### Truncation
    After 1000 steps (10 s of simulated time) through ``gym.make``'s ``max_episode_steps``
    (``gym.make("GaeTARS-v0", max_episode_steps=N)`` changes it).

    ## Physics
    ``integrator="implicitfast"``, timestep 0.005 s, the constraint solver's warm start disabled (so that
    the single and the batched env integrate alike). It costs TARS up to ≈ 18 % of its physics time while
    it stands on its four blocks (``benchmarks/env_step.py``: 22.5 µs per step with it, 26.5 without, zero
    action) and nothing measurable under random actions.

    ## Arguments
    ``gym.make("GaeTARS-v0", impact_cost_weight=1e-4, ...)``:

    | Parameter               | Type  | Default            | Description                                             |
    |-------------------------|-------|--------------------|---------------------------------------------------------|
    | `xml_file`              | str   | bundled model      | absolute path of the MJCF model                         |
    | `forward_reward_weight` | float | 1.0                | weight of the centre-of-mass x velocity                 |
    | `ctrl_cost_weight`      | float | 1e-6               | weight of ‖τ‖² (N² m²)                                  |
    | `impact_cost_weight`    | float | 1e-5               | weight of e² (N²), e the block force above the weight   |
    | `alive_reward`          | float | 1.0                | reward per non-terminal step                            |
    | `fall_threshold`        | float | 0.3                | axle height (m) below which the robot has fallen        |

    The other keywords are the humanoid's, with the same defaults (:class:`gae_envs.humanoid.GaeHumanoidEnv`):
    `frame_skip` (2, a control step of 0.01 s), `terminate_when_fallen` (True), `reset_noise_scale` (0.02),
    `exclude_current_positions_from_observation` (False), `camera_name` ("track") and ``render_mode``, ``width``,
    ``height``, ``camera_id``. A number that is not finite and ≥ 0, or a ``frame_skip`` that is not an integer ≥ 1,
    raises ``ValueError`` naming the argument (:class:`gae_envs.terms.RewardCoefficients` checks the reward
    coefficients and the fall criterion).

    ## Version History
    * v0 (sb3-gae 0.1, unreleased; changed in place again): the outer blocks hang at y = ±0.25 m (were ±0.15 m,
      a stance 0.39 m wide), because the policies learned on the narrow stance toppled sideways after 4–9 s
      (the axle tilting past 50° over about half a second, ``benchmarks/results/gait/README.md``); the
      ``exclude_current_positions_from_observation`` keyword. Results made before this change say so.
    * v0 (sb3-gae 0.1, unreleased; changed in place): the impact term is the blocks' net force in excess
      of the weight (was the squared contact force of each block); alive bonus 1.0 (was 0.05); the reset
      rests the lowest block on the floor; a non-finite action is unstable and ends the episode; the terms
      come from MJCF sensors, the forward velocity is the mean centre-of-mass velocity over the substeps;
      warm start disabled.
    * v0 (first version): initial version (sb3-gae 0.1).
    """

    root_body = "axle"
    model_file = "gae_tars.xml"
    defaults = {"ctrl_cost_weight": 1e-6, "alive_reward": 1.0, "fall_threshold": 0.3}  # noqa: RUF012 (read once, by GaeLocomotionEnv.__init_subclass__)
