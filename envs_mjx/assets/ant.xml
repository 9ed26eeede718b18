<!-- The 8-joint ant of MuJoCo's standard model (torso sphere, four two-segment legs), in free
     space. Task scenes add walls, blocks and raised floors to this file's worldbody (see
     envs_mjx/ant_model.py); the ant itself is the same in every scene, so skills transfer.

     Contacts: only the torso and the four foot spheres collide, and only with the floor
     (the feet by contype/conaffinity bits, the torso by the pair below) and with the scene's
     walls and blocks (explicit pairs added by ant_model.py). Leg capsules never collide:
     MJX evaluates every candidate pair on every step, and the feet and torso are what touch
     the world. The torso touches the floor only when the ant has fallen, so its contact is
     frictionless: one constraint row instead of four. -->
<mujoco model="ant">
  <compiler angle="degree" inertiafromgeom="true"/>
  <!-- 0.02 s physics steps: the paper's ant acts on every one, HIRO's low-torque ant holds
       each action for 5 (envs_mjx/ant.py, FRAMES). One Newton
       iteration with 4 line-search steps holds the ant stable (tests/test_ant.py checks
       long random rollouts); Euler damping is off so joint damping costs no extra solve. -->
  <option timestep="0.02" solver="Newton" iterations="1" ls_iterations="4">
    <flag eulerdamp="disable"/>
  </option>
  <default>
    <joint armature="1" damping="1" limited="true"/>
    <geom contype="0" conaffinity="0" condim="3" density="5.0" friction="1 0.5 0.5" margin="0.01"
          rgba="0.8 0.6 0.4 1"/>
    <motor ctrllimited="true" ctrlrange="-1 1" gear="150"/>
  </default>
  <asset>
    <texture name="grid" type="2d" builtin="checker" width="256" height="256" rgb1="0.2 0.3 0.4" rgb2="0.3 0.4 0.5"/>
    <material name="grid" texture="grid" texrepeat="20 20" reflectance="0.1"/>
  </asset>
  <worldbody>
    <light directional="true" pos="0 0 10" dir="0 0 -1" diffuse="0.9 0.9 0.9"/>
    <geom name="floor" type="plane" size="60 60 0.1" material="grid" conaffinity="1"/>
    <body name="torso" pos="0 0 0.75">
      <camera name="track" mode="trackcom" pos="0 -4 2" xyaxes="1 0 0 0 0.45 0.9"/>
      <freejoint name="root"/>
      <geom name="torso" type="sphere" size="0.25"/>
      <body name="front_left_leg">
        <geom name="aux_1" type="capsule" fromto="0 0 0 0.2 0.2 0" size="0.08"/>
        <body name="aux_1" pos="0.2 0.2 0">
          <joint name="hip_1" type="hinge" axis="0 0 1" range="-30 30"/>
          <geom name="leg_1" type="capsule" fromto="0 0 0 0.2 0.2 0" size="0.08"/>
          <body pos="0.2 0.2 0">
            <joint name="ankle_1" type="hinge" axis="-1 1 0" range="30 70"/>
            <geom name="shin_1" type="capsule" fromto="0 0 0 0.4 0.4 0" size="0.08"/>
            <geom name="foot_1" type="sphere" pos="0.4 0.4 0" size="0.08" mass="0" contype="1"/>
          </body>
        </body>
      </body>
      <body name="front_right_leg">
        <geom name="aux_2" type="capsule" fromto="0 0 0 -0.2 0.2 0" size="0.08"/>
        <body name="aux_2" pos="-0.2 0.2 0">
          <joint name="hip_2" type="hinge" axis="0 0 1" range="-30 30"/>
          <geom name="leg_2" type="capsule" fromto="0 0 0 -0.2 0.2 0" size="0.08"/>
          <body pos="-0.2 0.2 0">
            <joint name="ankle_2" type="hinge" axis="1 1 0" range="-70 -30"/>
            <geom name="shin_2" type="capsule" fromto="0 0 0 -0.4 0.4 0" size="0.08"/>
            <geom name="foot_2" type="sphere" pos="-0.4 0.4 0" size="0.08" mass="0" contype="1"/>
          </body>
        </body>
      </body>
      <body name="back_left_leg">
        <geom name="aux_3" type="capsule" fromto="0 0 0 -0.2 -0.2 0" size="0.08"/>
        <body name="aux_3" pos="-0.2 -0.2 0">
          <joint name="hip_3" type="hinge" axis="0 0 1" range="-30 30"/>
          <geom name="leg_3" type="capsule" fromto="0 0 0 -0.2 -0.2 0" size="0.08"/>
          <body pos="-0.2 -0.2 0">
            <joint name="ankle_3" type="hinge" axis="-1 1 0" range="-70 -30"/>
            <geom name="shin_3" type="capsule" fromto="0 0 0 -0.4 -0.4 0" size="0.08"/>
            <geom name="foot_3" type="sphere" pos="-0.4 -0.4 0" size="0.08" mass="0" contype="1"/>
          </body>
        </body>
      </body>
      <body name="back_right_leg">
        <geom name="aux_4" type="capsule" fromto="0 0 0 0.2 -0.2 0" size="0.08"/>
        <body name="aux_4" pos="0.2 -0.2 0">
          <joint name="hip_4" type="hinge" axis="0 0 1" range="-30 30"/>
          <geom name="leg_4" type="capsule" fromto="0 0 0 0.2 -0.2 0" size="0.08"/>
          <body pos="0.2 -0.2 0">
            <joint name="ankle_4" type="hinge" axis="1 1 0" range="30 70"/>
            <geom name="shin_4" type="capsule" fromto="0 0 0 0.4 -0.4 0" size="0.08"/>
            <geom name="foot_4" type="sphere" pos="0.4 -0.4 0" size="0.08" mass="0" contype="1"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <contact>
    <pair geom1="torso" geom2="floor" condim="1"/>
  </contact>
  <actuator>
    <motor name="hip_4" joint="hip_4"/>
    <motor name="ankle_4" joint="ankle_4"/>
    <motor name="hip_1" joint="hip_1"/>
    <motor name="ankle_1" joint="ankle_1"/>
    <motor name="hip_2" joint="hip_2"/>
    <motor name="ankle_2" joint="ankle_2"/>
    <motor name="hip_3" joint="hip_3"/>
    <motor name="ankle_3" joint="ankle_3"/>
  </actuator>
</mujoco>
