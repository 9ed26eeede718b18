<!-- Planar point mass for the multi-goal experiment (paper section 5.3).
     Velocity actuators make the commanded action a velocity: ctrlrange bounds the speed per axis. -->
<mujoco model="pointmass">
  <option timestep="0.05" gravity="0 0 0" integrator="Euler"/>
  <worldbody>
    <body name="mass" pos="0 0 0">
      <joint name="x" type="slide" axis="1 0 0"/>
      <joint name="y" type="slide" axis="0 1 0"/>
      <geom name="mass" type="sphere" size="0.1" mass="1" contype="0" conaffinity="0"/>
    </body>
  </worldbody>
  <actuator>
    <velocity name="vx" joint="x" kv="10" ctrlrange="-1 1" ctrllimited="true"/>
    <velocity name="vy" joint="y" kv="10" ctrlrange="-1 1" ctrllimited="true"/>
  </actuator>
</mujoco>
