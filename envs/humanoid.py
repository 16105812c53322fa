"""``GaeHumanoid-v0``: the GAE paper's 3D biped (§6.2, Figure 1), 33 state dimensions and 10 actuators."""

from __future__ import annotations

from typing import Any

from gymnasium.utils import EzPickle

from .base import GaeLocomotionEnv, asset_path

__all__ = ["GaeHumanoidEnv"]


class GaeHumanoidEnv(GaeLocomotionEnv, EzPickle):
    r"""
    ## Description
    The 3D bipedal walking task of "High-Dimensional Continuous Control Using Generalized Advantage
    Estimation" (Schulman, Moritz, Levine, Jordan and Abbeel, 2016, §6.2). The robot is a humanoid of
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
    state dimensions of the paper. Nothing is excluded: the x-y position of the root is observed.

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
    ``reward = reward_forward + reward_ctrl + reward_impact + reward_alive``, each term in ``info``:

    - ``reward_forward = forward_reward_weight * x_velocity``, with ``x_velocity`` the velocity of the
      robot's centre of mass along x over the step, (x_com(t + dt) − x_com(t)) / dt (positive forward).
    - ``reward_ctrl = -ctrl_cost_weight * ‖τ‖²``, τ the 10 joint torques actually applied (N m).
    - ``reward_impact = -impact_cost_weight * ‖f‖²``, f the net contact force on each foot (normal and
      friction, N), ‖f‖² summed over both feet and averaged over the MuJoCo substeps of the step.
      Quiet standing costs ≈ 0.1, a single-support phase ≈ 0.2, a hard landing much more.
    - ``reward_alive = alive_reward`` if the new state is not terminal, else 0.

    Defaults are the paper's humanoid coefficients, 1·v − 1e-5‖τ‖² − 1e-5‖f‖² + 0.2.
    ``info`` also holds ``cost`` (= −reward, the paper's cost), ``x_velocity``, ``x_position`` (root x),
    ``root_height`` and ``unstable``.

    ## Starting State
    The reference configuration is the standing pose of the MJCF: soles on the floor, root at
    (0, 0, 1.15) m, upright, every hinge at 0 (legs straight, arms hanging), at rest. Uniform noise in
    [−reset_noise_scale, reset_noise_scale] is added to the root position, each hinge angle and each
    velocity; the root orientation is rotated by a rotation vector drawn from the same cube. The first
    step's impact term includes the feet settling onto the floor. With zero action the robot stays up
    for about 1.7 s (170 steps) before toppling; a joint-space PD controller holding the reference pose
    keeps it standing (and earns ≈ +0.1 per step).

    ## Episode End
    ### Termination
    - the root (torso) height ``qpos[2]`` falls below ``fall_threshold`` (0.8 m, 70 % of the standing
      1.15 m, as in the original work: a deep squat stays above it, kneeling or toppling goes below), or
    - the simulation becomes unstable (NaN/inf state or a MuJoCo bad-qpos/qvel/qacc warning): the step
      returns the last finite observation, zero forward and impact terms, ``info["unstable"] = True``.
    ### Truncation
    After 1000 steps (10 s of simulated time) through ``gym.make``'s ``max_episode_steps``
    (``gym.make("GaeHumanoid-v0", max_episode_steps=N)`` changes it).

    ## Arguments
    ``gym.make("GaeHumanoid-v0", ctrl_cost_weight=1e-4, ...)``:

    | Parameter               | Type  | Default            | Description                                             |
    |-------------------------|-------|--------------------|---------------------------------------------------------|
    | `xml_file`              | str   | bundled model      | absolute path of the MJCF model                         |
    | `frame_skip`            | int   | 2                  | MuJoCo steps (0.005 s) per step: control step 0.01 s    |
    | `forward_reward_weight` | float | 1.0                | weight of the centre-of-mass x velocity                 |
    | `ctrl_cost_weight`      | float | 1e-5               | weight of ‖τ‖² (N² m²)                                  |
    | `impact_cost_weight`    | float | 1e-5               | weight of ‖f‖² (N²)                                     |
    | `alive_reward`          | float | 0.2                | reward per non-terminal step                            |
    | `fall_threshold`        | float | 0.8                | root height (m) below which the robot has fallen        |
    | `terminate_when_fallen` | bool  | True               | whether falling ends the episode                        |
    | `reset_noise_scale`     | float | 0.02               | half-width of the uniform reset noise                   |
    | `camera_name`           | str   | "track"            | camera for rgb/depth rendering (tracks the robot)       |
    | `**kwargs`              |       |                    | ``render_mode``, ``width``, ``height``, ``camera_id``   |

    ## Version History
    * v0: initial version (sb3-gae 0.1).
    """

    root_body = "torso"

    def __init__(
        self,
        xml_file: str = asset_path("gae_humanoid.xml"),
        frame_skip: int = 2,
        forward_reward_weight: float = 1.0,
        ctrl_cost_weight: float = 1e-5,
        impact_cost_weight: float = 1e-5,
        alive_reward: float = 0.2,
        fall_threshold: float = 0.8,
        terminate_when_fallen: bool = True,
        reset_noise_scale: float = 0.02,
        camera_name: str | None = "track",
        **kwargs: Any,
    ) -> None:
        # every argument by keyword, once for pickling (EzPickle) and once for the env itself
        params: dict[str, Any] = dict(
            xml_file=xml_file,
            frame_skip=frame_skip,
            forward_reward_weight=forward_reward_weight,
            ctrl_cost_weight=ctrl_cost_weight,
            impact_cost_weight=impact_cost_weight,
            alive_reward=alive_reward,
            fall_threshold=fall_threshold,
            terminate_when_fallen=terminate_when_fallen,
            reset_noise_scale=reset_noise_scale,
            camera_name=camera_name,
        )
        EzPickle.__init__(self, **params, **kwargs)
        GaeLocomotionEnv.__init__(self, **params, **kwargs)
