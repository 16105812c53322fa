<!--
  GaeHumanoid: a 3D biped for the GAE paper's humanoid task (Schulman et al., section 6.2).
  Written for sb3-gae (gae_envs); MIT licence, like the rest of the project.

  Degrees of freedom: a free-floating root (the torso, 7 qpos / 6 qvel) and 10 actuated hinges,
  per leg hip roll, hip pitch and knee, per arm shoulder pitch and shoulder roll: nq = 17, nv = 16.
  The feet are rigid with the shins (no ankles), as in the paper's 10-actuator model.

  Frame: x forward, y to the robot's left, z up. Standing reference: soles on the floor,
  torso origin (the root) at z = 1.15 m, all hinge angles 0.
  Total mass 14.3 kg (torso 7.5, each leg 2.8, each arm 0.6): light enough that quiet standing costs
  less than the alive bonus under the paper's impact cost (see docs/envs.md).
-->
<mujoco model="gae_humanoid">
  <compiler angle="degree" autolimits="true"/>
  <!-- control step 0.01 s = timestep 0.005 s x frame_skip 2 -->
  <!-- warmstart off: mujoco.rollout cannot carry the solver's warm start from one step to the next, and the
       single env and the batched one must integrate the same way (gae_envs.terms; cost: see the env card) -->
  <option timestep="0.005" integrator="implicitfast">
    <flag warmstart="disable"/>
  </option>

  <visual>
    <global offwidth="640" offheight="480" azimuth="90" elevation="-15"/>
    <quality shadowsize="2048"/>
    <map znear="0.01" zfar="60"/>
  </visual>

  <default>
    <joint type="hinge" damping="2" armature="0.02"/>
    <geom condim="3" friction="1 0.05 0.05" contype="1" conaffinity="1" rgba="0.82 0.62 0.42 1"/>
    <motor ctrlrange="-1 1"/>
    <default class="foot">
      <geom type="box" rgba="0.25 0.28 0.34 1"/>
    </default>
  </default>

  <asset>
    <texture name="sky" type="skybox" builtin="gradient" rgb1="0.55 0.7 0.9" rgb2="0.1 0.12 0.18" width="256" height="256"/>
    <texture name="checker" type="2d" builtin="checker" rgb1="0.32 0.36 0.40" rgb2="0.22 0.25 0.28" width="256" height="256"/>
    <material name="floor" texture="checker" texrepeat="1 1" texuniform="true" reflectance="0.1"/>
  </asset>

  <worldbody>
    <light name="sky" directional="true" pos="0 0 6" dir="0 0 -1" diffuse="0.4 0.4 0.4" specular="0.05 0.05 0.05" castshadow="false"/>
    <geom name="floor" type="plane" size="0 0 0.1" material="floor" rgba="1 1 1 1"/>

    <body name="torso" pos="0 0 1.15">
      <freejoint name="root"/>
      <light name="spot" mode="trackcom" pos="0.8 -0.6 3" dir="-0.27 0.2 -1" diffuse="0.6 0.6 0.6" specular="0.1 0.1 0.1" cutoff="45" castshadow="true"/>
      <!-- tracking camera: follows the centre of mass, looks at the robot from its front right -->
      <camera name="track" mode="trackcom" pos="1.9 -2.3 0.35" xyaxes="0.771 0.637 0 -0.126 0.152 0.980"/>
      <geom name="pelvis" type="capsule" fromto="0 -0.08 -0.26 0 0.08 -0.26" size="0.08" mass="1.5"/>
      <geom name="trunk" type="capsule" fromto="0 0 -0.18 0 0 0.1" size="0.1" mass="3.5"/>
      <geom name="chest" type="capsule" fromto="0 -0.13 0.15 0 0.13 0.15" size="0.07" mass="1.5"/>
      <geom name="head" type="sphere" pos="0 0 0.34" size="0.1" mass="1"/>
      <geom name="visor" type="box" pos="0.085 0 0.36" size="0.03 0.07 0.025" mass="0.001" contype="0" conaffinity="0" rgba="0.15 0.17 0.2 1"/>

      <!-- left leg -->
      <body name="thigh_left" pos="0 0.09 -0.3">
        <joint name="hip_roll_left" axis="1 0 0" range="-25 45"/>
        <joint name="hip_pitch_left" axis="0 1 0" range="-110 35"/>
        <geom name="thigh_left" type="capsule" fromto="0 0 0 0 0 -0.4" size="0.055" mass="1.5"/>
        <body name="shin_left" pos="0 0 -0.4">
          <joint name="knee_left" axis="0 1 0" range="-3 150"/>
          <geom name="shin_left" type="capsule" fromto="0 0 0 0 0 -0.37" size="0.045" mass="0.9"/>
          <geom name="foot_left" class="foot" pos="0.02 0 -0.425" size="0.1 0.05 0.025" mass="0.4"/>
        </body>
      </body>

      <!-- right leg: mirror image; hip roll axis flipped so that positive is abduction on both sides -->
      <body name="thigh_right" pos="0 -0.09 -0.3">
        <joint name="hip_roll_right" axis="-1 0 0" range="-25 45"/>
        <joint name="hip_pitch_right" axis="0 1 0" range="-110 35"/>
        <geom name="thigh_right" type="capsule" fromto="0 0 0 0 0 -0.4" size="0.055" mass="1.5"/>
        <body name="shin_right" pos="0 0 -0.4">
          <joint name="knee_right" axis="0 1 0" range="-3 150"/>
          <geom name="shin_right" type="capsule" fromto="0 0 0 0 0 -0.37" size="0.045" mass="0.9"/>
          <geom name="foot_right" class="foot" pos="0.02 0 -0.425" size="0.1 0.05 0.025" mass="0.4"/>
        </body>
      </body>

      <!-- arms: one rigid limb each, two shoulder joints (pitch: negative swings forward; roll: positive abducts) -->
      <body name="arm_left" pos="0 0.22 0.15">
        <joint name="shoulder_pitch_left" axis="0 1 0" range="-150 60"/>
        <joint name="shoulder_roll_left" axis="1 0 0" range="-10 110"/>
        <geom name="arm_left" type="capsule" fromto="0 0 0 0 0 -0.46" size="0.04" mass="0.6"/>
      </body>
      <body name="arm_right" pos="0 -0.22 0.15">
        <joint name="shoulder_pitch_right" axis="0 1 0" range="-150 60"/>
        <joint name="shoulder_roll_right" axis="-1 0 0" range="-10 110"/>
        <geom name="arm_right" type="capsule" fromto="0 0 0 0 0 -0.46" size="0.04" mass="0.6"/>
      </body>
    </body>
  </worldbody>

  <!-- torque = gear * action, action in [-1, 1] (N m) -->
  <actuator>
    <motor name="hip_roll_left" joint="hip_roll_left" gear="30"/>
    <motor name="hip_pitch_left" joint="hip_pitch_left" gear="40"/>
    <motor name="knee_left" joint="knee_left" gear="40"/>
    <motor name="hip_roll_right" joint="hip_roll_right" gear="30"/>
    <motor name="hip_pitch_right" joint="hip_pitch_right" gear="40"/>
    <motor name="knee_right" joint="knee_right" gear="40"/>
    <motor name="shoulder_pitch_left" joint="shoulder_pitch_left" gear="8"/>
    <motor name="shoulder_roll_left" joint="shoulder_roll_left" gear="8"/>
    <motor name="shoulder_pitch_right" joint="shoulder_pitch_right" gear="8"/>
    <motor name="shoulder_roll_right" joint="shoulder_roll_right" gear="8"/>
  </actuator>

  <!-- what gae_envs.terms reads after every mj_step (evaluated before the integration of that substep) -->
  <sensor>
    <subtreelinvel name="com_vel" body="torso"/>
    <contact name="impact_foot_left" geom1="floor" geom2="foot_left" data="force" reduce="netforce"/>
    <contact name="impact_foot_right" geom1="floor" geom2="foot_right" data="force" reduce="netforce"/>
    <jointactuatorfrc name="torque_hip_roll_left" joint="hip_roll_left"/>
    <jointactuatorfrc name="torque_hip_pitch_left" joint="hip_pitch_left"/>
    <jointactuatorfrc name="torque_knee_left" joint="knee_left"/>
    <jointactuatorfrc name="torque_hip_roll_right" joint="hip_roll_right"/>
    <jointactuatorfrc name="torque_hip_pitch_right" joint="hip_pitch_right"/>
    <jointactuatorfrc name="torque_knee_right" joint="knee_right"/>
    <jointactuatorfrc name="torque_shoulder_pitch_left" joint="shoulder_pitch_left"/>
    <jointactuatorfrc name="torque_shoulder_roll_left" joint="shoulder_roll_left"/>
    <jointactuatorfrc name="torque_shoulder_pitch_right" joint="shoulder_pitch_right"/>
    <jointactuatorfrc name="torque_shoulder_roll_right" joint="shoulder_roll_right"/>
  </sensor>
</mujoco>
