<!-- The paper's 2-D pusher: a planar arm of three links (0.6, 0.6, 0.4 m) without gravity,
     turning about z at the origin, and a puck that slides in the plane. 0.01 s physics steps,
     5 per control step; one Newton iteration holds it (tests/test_pusher.py). Torques up to
     3 (actions in [-1, 1] times the gear). The puck's slide joints are damped in place of
     table friction. Only the arm's links and fingertip touch the puck (pairs below). -->
<mujoco model="pusher2d">
  <compiler angle="radian" inertiafromgeom="true"/>
  <option timestep="0.01" gravity="0 0 0" solver="Newton" iterations="1" ls_iterations="4">
    <flag eulerdamp="disable"/>
  </option>
  <default>
    <joint type="hinge" axis="0 0 1" limited="true" damping="0.5" armature="0.05"/>
    <geom contype="0" conaffinity="0" condim="3" density="100" friction="0.5 0.01 0.01" rgba="0.8 0.6 0.4 1"/>
    <motor ctrllimited="true" ctrlrange="-1 1" gear="3"/>
  </default>
  <worldbody>
    <light directional="true" pos="0 0 5" dir="0 0 -1"/>
    <geom name="table" type="plane" pos="0 0 -0.1" size="2 2 0.1" rgba="0.6 0.65 0.7 1"/>
    <site name="goal" type="cylinder" pos="-1 -1 -0.09" size="0.1 0.005" rgba="0.2 0.8 0.2 1"/>
    <body name="link0">
      <joint name="shoulder" limited="false"/>
      <geom name="link0" type="capsule" fromto="0 0 0 0.6 0 0" size="0.04"/>
      <body name="link1" pos="0.6 0 0">
        <joint name="elbow" range="-2.6 2.6"/>
        <geom name="link1" type="capsule" fromto="0 0 0 0.6 0 0" size="0.04"/>
        <body name="link2" pos="0.6 0 0">
          <joint name="wrist" range="-2.6 2.6"/>
          <geom name="link2" type="capsule" fromto="0 0 0 0.4 0 0" size="0.04"/>
          <geom name="fingertip" type="sphere" pos="0.4 0 0" size="0.05" rgba="0.9 0.3 0.3 1"/>
        </body>
      </body>
    </body>
    <body name="puck">
      <joint name="puck_x" type="slide" axis="1 0 0" limited="false" damping="0.5" armature="0"/>
      <joint name="puck_y" type="slide" axis="0 1 0" limited="false" damping="0.5" armature="0"/>
      <geom name="puck" type="sphere" size="0.08" rgba="0.2 0.3 0.9 1"/>
    </body>
  </worldbody>
  <contact>
    <pair geom1="link0" geom2="puck"/>
    <pair geom1="link1" geom2="puck"/>
    <pair geom1="link2" geom2="puck"/>
    <pair geom1="fingertip" geom2="puck"/>
  </contact>
  <actuator>
    <motor name="shoulder" joint="shoulder"/>
    <motor name="elbow" joint="elbow"/>
    <motor name="wrist" joint="wrist"/>
  </actuator>
</mujoco>
