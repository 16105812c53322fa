"""``GaeHumanoid-v0``: the GAE paper's 3D biped (§6.2, Figure 1), 33 state dimensions and 10 actuators."""

from __future__ import annotations

from .base import GaeLocomotionEnv

__all__ = ["GaeHumanoidEnv"]


class GaeHumanoidEnv(GaeLocomotionEnv):
    r"""
    ## Description
    The 3D humanoid walking task of the GAE paper (Schulman et al., "High-Dimensional
    Continuous Control Using Generalized Advantage Estimation", arXiv:1506.02438, §6.2, Figure 1). The robot is a humanoid of
    our own design (``gae_envs/assets/gae_humanoid.xml``): a torso with a head, two legs of a thigh
    and a shin with a rigid foot (there are no ankles), and two single-piece arms. It stands 1.59 m tall
    and weighs 14.3 kg. Its root (the torso) floats freely; 10 hinges are actuated: per leg hip roll,
    hip pitch and knee, per arm two shoulder joints. The goal is to move forward (along +x) as fast as
    possible without falling, with little torque and gentle foot impacts: the paper's cost,
    "linear reward for forward progress, quadratic costs on torques, quadratic costs on foot impacts
    (to discourage hopping gaits), a constant reward for being in a non-terminal state", turned into
    a reward. The task is under-actuated (no ankles, a floating base) and full of contact discontinuities.

    ## Action Space
    ``Box(-1, 1, (10,), float32)``: the motor commands, multiplied by each motor's gear to give the joint
    torque (N m). Values outside [-1, 1] are clipped (the actuators' control range).

    | Num | Actuator (joint)       | Gear (N m) |
    |-----|------------------------|------------|
    | 0   | hip_roll_left          | 30         |
    | 1   | hip_pitch_left         | 40         |
    | 2   | knee_left              | 40         |
    | 3   | hip_roll_right         | 30         |
    | 4   | hip_pitch_right        | 40         |
    | 5   | knee_right             | 40         |
    | 6   | shoulder_pitch_left    | 8          |
    | 7   | shoulder_roll_left     | 8          |
    | 8   | shoulder_pitch_right   | 8          |
    | 9   | shoulder_roll_right    | 8          |

    Sign conventions: hip and shoulder pitch negative swings the limb forward, knee positive flexes,
    hip and shoulder roll positive abducts (moves the limb away from the body) on both sides.

    ## Observation Space
    ``Box(-inf, inf, (33,), float64)``: the full MuJoCo state, ``qpos`` (17) then ``qvel`` (16), the 33
    state dimensions of the paper, the x-y position of the root included. With
    ``exclude_current_positions_from_observation=True`` (Gymnasium's keyword for its MuJoCo tasks) the observation
    is the state without ``qpos[0:2]``, rows 2 onward of the table below; ``info["x_position"]`` stays.

    | Num   | Observation                                               | Unit  |
    |-------|-----------------------------------------------------------|-------|
    | 0     | root x position                                           | m     |
    | 1     | root y position                                           | m     |
    | 2     | root z position (height; the fall criterion)              | m     |
    | 3-6   | root orientation quaternion (w, x, y, z)                  |       |
    | 7     | hip_roll_left angle                                       | rad   |
    | 8     | hip_pitch_left angle                                      | rad   |
    | 9     | knee_left angle                                           | rad   |
    | 10    | hip_roll_right angle                                      | rad   |
    | 11    | hip_pitch_right angle                                     | rad   |
    | 12    | knee_right angle                                          | rad   |
    | 13    | shoulder_pitch_left angle                                 | rad   |
    | 14    | shoulder_roll_left angle                                  | rad   |
    | 15    | shoulder_pitch_right angle                                | rad   |
    | 16    | shoulder_roll_right angle                                 | rad   |
    | 17-19 | root linear velocity (x, y, z), world frame               | m/s   |
    | 20-22 | root angular velocity (x, y, z), torso frame              | rad/s |
    | 23-32 | angular velocities of the hinges 7-16, in the same order  | rad/s |

    ## Rewards
    ``reward = reward_forward + reward_ctrl + reward_impact + reward_alive``, each term in ``info``, computed
    by :func:`gae_envs.terms.compute_step` from the MJCF's sensors after each of the ``frame_skip``
    MuJoCo substeps:

    - ``reward_forward = forward_reward_weight * x_velocity``, ``x_velocity`` the x velocity of the robot's
      centre of mass (``subtreelinvel`` of the torso) averaged over the substeps (m/s, positive forward).
    - ``reward_ctrl = -ctrl_cost_weight * ‖τ‖²``, τ the 10 joint torques actually applied (N m).
    - ``reward_impact = -impact_cost_weight * e²``, ``e = max(0, ‖f_left + f_right‖ − m g)``: the net contact
      force of the floor on the feet (normal and friction, N) in excess of the robot's weight m g = 140.3 N,
      e² averaged over the substeps.
    - ``reward_alive = alive_reward`` if the new state is not terminal, else 0.

    The paper names the four terms ("linear reward for forward progress, quadratic costs on torques,
    quadratic costs on foot impacts (to discourage hopping gaits), a constant reward for being in a
    non-terminal state") but gives neither their exact form nor their coefficients: both are ours.

    *The impact term (our design).* The feet must carry the robot's weight whenever it stands, walks or
    runs, so a cost on the contact force itself charges the static load of standing (the first version of
    this env did: quiet standing cost half the alive bonus, single support all of it). By Newton's second
    law the net force of the floor on the feet, while only the feet touch it, is ``m g + m a_com``: its
    excess over the weight is the force that accelerates the centre of mass upwards, which is what an
    impact is. e is zero in any supported pose however the weight is shared between the feet (standing,
    single support, weight shifts, a smooth walk) and large when the floor has to stop a falling or
    hopping body: landing from 30 cm costs more than the alive bonus in a step. The excess over the total
    weight rather than each foot's share, so that shifting the weight from one foot to the other is free,
    and the net force rather than each contact point's, so that the value does not depend on how many
    contact points MuJoCo uses for one foot.

    *The alive bonus (our choice).* 2.0 per step, ten times the first version's 0.2. The reward audit
    (``benchmarks/reward_audit.py``, ``benchmarks/results/reward_audit``) found that under 0.2 standing
    still for a whole episode was worth 7.7 discounted (γ = 0.99), barely more than toppling over with zero
    action (5.1), and the committed 1M-step policies' lunge (≈ 15 undiscounted) as much as toppling. 1.0
    made staying up pay (standing 100 discounted against 27–73 for a dive, random or zero actions), but the
    forward term still outweighed it in a fast gait: trained with the zoo recipe (10M steps), two of three
    seeds learned a bounding run at 1.5 m/s that fell after about 2.7 s (268 and 280 of 1000 steps; the
    third ran 1000 steps at 2.0 m/s). Under 2.0 all three seeds walk or run the whole episode (10 of 10
    deterministic episodes of 1000 steps each); docs/results.md, "Gaits of the robots", has the speeds. Torque weight 1e-5
    and impact weight 1e-5 are the first version's.

    ``info`` also holds ``cost`` (= −reward, the paper's cost), ``x_velocity``, ``x_position`` (root x),
    ``root_height`` and ``unstable``.

    ## Starting State
    The reference configuration is the standing pose of the MJCF: soles on the floor, root at
    (0, 0, 1.15) m, upright, every hinge at 0 (legs straight, arms hanging), at rest ("a uniform
    distribution centered on a reference configuration", as in the paper; the width is ours). Uniform noise
    in [−reset_noise_scale, reset_noise_scale] is added to the root's x-y position, each hinge angle and each
    velocity; the root orientation is rotated by a rotation vector drawn from the same cube. The root height
    is then set so that the lower foot just touches the floor (:func:`gae_envs.terms.sample_reset_state`):
    no start has a foot inside the floor (which cost up to 2.5 of impact on the first step in the first
    version) or above it. With zero action the robot stays up for about 1.6 s (160 steps) before
    toppling; a joint-space PD controller holding the reference pose keeps it standing.

    ## Episode End
    ### Termination
    - the root (torso) height ``qpos[2]`` falls below ``fall_threshold``. The paper terminates episodes "when
      the height of the root link crossed a falling threshold" without giving it; 0.8 m is our choice: 70 %
      of the standing 1.15 m, so that a deep squat stays above it and kneeling or toppling goes below; or
    - the step is unstable (``info["unstable"] = True``): a NaN or infinite action entry (MuJoCo would zero
      it silently and the step would earn the best control cost), a non-finite state, or a MuJoCo
      bad-qpos/qvel/qacc warning after which MuJoCo resets its data. The step returns the last finite
      observation, zero forward, impact and alive terms, and the largest control cost an action in [-1, 1]
      can have.
    ### Truncation
    After 1000 steps (10 s of simulated time) through ``gym.make``'s ``max_episode_steps``
    (``gym.make("GaeHumanoid-v0", max_episode_steps=N)`` changes it).

    ## Physics
    ``integrator="implicitfast"``, timestep 0.005 s, and the constraint solver's warm start disabled
    (``<flag warmstart="disable"/>``): ``mujoco.rollout``, which steps the batched env, cannot carry the
    warm start from one step to the next, and both paths must integrate alike. It costs the humanoid no
    measurable physics time (``benchmarks/env_step.py``: 23.5 µs per step with it, 23.0 without, zero action).

    ## Arguments
    ``gym.make("GaeHumanoid-v0", ctrl_cost_weight=1e-4, ...)``:

    | Parameter               | Type  | Default            | Description                                             |
    |-------------------------|-------|--------------------|---------------------------------------------------------|
    | `xml_file`              | str   | bundled model      | absolute path of the MJCF model                         |
    | `frame_skip`            | int   | 2                  | MuJoCo steps (0.005 s) per step: control step 0.01 s    |
    | `forward_reward_weight` | float | 1.0                | weight of the centre-of-mass x velocity                 |
    | `ctrl_cost_weight`      | float | 1e-5               | weight of ‖τ‖² (N² m²)                                  |
    | `impact_cost_weight`    | float | 1e-5               | weight of e² (N²), e the foot force above the weight    |
    | `alive_reward`          | float | 2.0                | reward per non-terminal step                            |
    | `fall_threshold`        | float | 0.8                | root height (m) below which the robot has fallen        |
    | `terminate_when_fallen` | bool  | True               | whether falling ends the episode                        |
    | `reset_noise_scale`     | float | 0.02               | half-width of the uniform reset noise                   |
    | `exclude_current_positions_from_observation` | bool | False | leave the root's x-y position out of the observation |
    | `camera_name`           | str   | "track"            | camera for rgb/depth rendering (tracks the robot)       |
    | `**kwargs`              |       |                    | ``render_mode``, ``width``, ``height``, ``camera_id``   |

    Every number must be finite and ≥ 0, and ``frame_skip`` an integer ≥ 1 (``ValueError`` naming the
    argument otherwise: :class:`gae_envs.terms.RewardCoefficients` for the reward coefficients and the fall
    criterion, :func:`gae_envs.terms.validate_env_kwargs` for the rest).

    ## Version History
    * v0 (sb3-gae 0.1, unreleased; changed in place, second time): alive bonus 2.0 (was 1.0, under which two
      of three trained seeds learned a fast gait that fell after about 2.7 s).
    * v0 (sb3-gae 0.1, unreleased; changed in place): the impact term is the feet's net force in excess of
      the weight (was the squared contact force of each foot, which charged standing); alive bonus 1.0
      (was 0.2); the reset rests the lower foot on the floor (the height noise started feet inside it);
      a non-finite action is unstable and ends the episode; the terms come from MJCF sensors, the
      forward velocity is the mean centre-of-mass velocity over the substeps (was the displacement over
      the step); warm start disabled.
    * v0 (first version): initial version (sb3-gae 0.1).
    """

    root_body = "torso"
    model_file = "gae_humanoid.xml"
    defaults = {"ctrl_cost_weight": 1e-5, "alive_reward": 2.0, "fall_threshold": 0.8}  # noqa: RUF012 (read once, by GaeLocomotionEnv.__init_subclass__)
