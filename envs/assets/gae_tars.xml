<!--
  GaeTARS: a walking robot inspired by TARS from the film Interstellar (2014), for the GAE paper's
  non-humanoid task (Schulman et al., section 6.2, Figure 2). Written for sb3-gae (gae_envs); MIT licence.

  Four upright rectangular blocks stand side by side (along y) and hang on one shared horizontal axle
  (along y) through their centres. The axle is the free-floating root (7 qpos / 6 qvel); each block
  turns about it on its own hinge driven by its own motor: nq = 11, nv = 10.

  Frame: x forward, y to the robot's left, z up. Standing reference: all blocks upright on their ends,
  axle at z = 0.5 m, hinge angles 0. Blocks: 1.0 m tall, 0.16 m deep (x), 0.09 m wide (y), 2 kg each;
  axle 0.5 kg; 8.5 kg in all. The inner blocks hang at y = ±0.05 m, the outer ones at ±0.25 m (the stance is
  0.59 m wide; it was 0.39 m with the outer blocks at ±0.15 m, over which the learned gaits toppled sideways).
  Blocks do not collide with each other, only with the floor.
-->
<mujoco model="gae_tars">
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
    <joint type="hinge" axis="0 1 0" range="-90 90" damping="1" armature="0.02"/>
    <!-- robot geoms: contype 2, conaffinity 1: they touch the floor (contype 1 / conaffinity 1) but not each other -->
    <geom condim="3" friction="1 0.05 0.05" contype="2" conaffinity="1"/>
    <motor ctrlrange="-1 1" gear="30"/>
    <default class="block">
      <geom type="box" size="0.08 0.045 0.5" mass="2" rgba="0.55 0.57 0.6 1"/>
    </default>
    <default class="trim">
      <geom type="box" size="0.081 0.035 0.02" mass="0.001" contype="0" conaffinity="0" rgba="0.15 0.16 0.18 1"/>
    </default>
  </default>

  <asset>
    <texture name="sky" type="skybox" builtin="gradient" rgb1="0.55 0.7 0.9" rgb2="0.1 0.12 0.18" width="256" height="256"/>
    <texture name="checker" type="2d" builtin="checker" rgb1="0.32 0.36 0.40" rgb2="0.22 0.25 0.28" width="256" height="256"/>
    <material name="floor" texture="checker" texrepeat="1 1" texuniform="true" reflectance="0.1"/>
  </asset>

  <worldbody>
    <light name="sky" directional="true" pos="0 0 6" dir="0 0 -1" diffuse="0.4 0.4 0.4" specular="0.05 0.05 0.05" castshadow="false"/>
    <geom name="floor" type="plane" size="0 0 0.1" material="floor" rgba="1 1 1 1" contype="1" conaffinity="1"/>

    <body name="axle" pos="0 0 0.5">
      <freejoint name="root"/>
      <light name="spot" mode="trackcom" pos="0.8 -0.6 3" dir="-0.27 0.2 -1" diffuse="0.6 0.6 0.6" specular="0.1 0.1 0.1" cutoff="45" castshadow="true"/>
      <!-- tracking camera: follows the centre of mass, looks at the robot from its front right -->
      <camera name="track" mode="trackcom" pos="1.7 -2 0.45" xyaxes="0.762 0.648 0 -0.121 0.143 0.982"/>
      <geom name="axle" type="cylinder" fromto="0 -0.305 0 0 0.305 0" size="0.02" mass="0.5" rgba="0.2 0.2 0.22 1"/>

      <body name="block_outer_left" pos="0 0.25 0">
        <joint name="hinge_outer_left"/>
        <geom name="block_outer_left" class="block"/>
        <geom name="trim_outer_left" class="trim" pos="0 0 0.3"/>
      </body>
      <body name="block_inner_left" pos="0 0.05 0">
        <joint name="hinge_inner_left"/>
        <geom name="block_inner_left" class="block"/>
        <geom name="trim_inner_left" class="trim" pos="0 0 0.3"/>
      </body>
      <body name="block_inner_right" pos="0 -0.05 0">
        <joint name="hinge_inner_right"/>
        <geom name="block_inner_right" class="block"/>
        <geom name="trim_inner_right" class="trim" pos="0 0 0.3"/>
      </body>
      <body name="block_outer_right" pos="0 -0.25 0">
        <joint name="hinge_outer_right"/>
        <geom name="block_outer_right" class="block"/>
        <geom name="trim_outer_right" class="trim" pos="0 0 0.3"/>
      </body>
    </body>
  </worldbody>

  <!-- torque = gear * action, action in [-1, 1] (N m) -->
  <actuator>
    <motor name="hinge_outer_left" joint="hinge_outer_left"/>
    <motor name="hinge_inner_left" joint="hinge_inner_left"/>
    <motor name="hinge_inner_right" joint="hinge_inner_right"/>
    <motor name="hinge_outer_right" joint="hinge_outer_right"/>
  </actuator>

  <!-- what gae_envs.terms reads after every mj_step (evaluated before the integration of that substep) -->
  <sensor>
    <subtreelinvel name="com_vel" body="axle"/>
    <contact name="impact_block_outer_left" geom1="floor" geom2="block_outer_left" data="force" reduce="netforce"/>
    <contact name="impact_block_inner_left" geom1="floor" geom2="block_inner_left" data="force" reduce="netforce"/>
    <contact name="impact_block_inner_right" geom1="floor" geom2="block_inner_right" data="force" reduce="netforce"/>
    <contact name="impact_block_outer_right" geom1="floor" geom2="block_outer_right" data="force" reduce="netforce"/>
    <jointactuatorfrc name="torque_hinge_outer_left" joint="hinge_outer_left"/>
    <jointactuatorfrc name="torque_hinge_inner_left" joint="hinge_inner_left"/>
    <jointactuatorfrc name="torque_hinge_inner_right" joint="hinge_inner_right"/>
    <jointactuatorfrc name="torque_hinge_outer_right" joint="hinge_outer_right"/>
  </sensor>
</mujoco>
