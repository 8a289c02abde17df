<!-- Table I beside an uncoupled target body with two slide joints, declared first, so the arm's
     joints sit at qpos[2], qpos[3]. -->
<mujoco model="target">
  <compiler angle="radian" inertiafromgeom="false" autolimits="true"/>
  <option timestep="0.001" integrator="RK4" gravity="0 0 -9.81">
    <flag contact="disable"/>
  </option>
  <worldbody>
    <body name="target" pos="0.6 0.5 0.2">
      <joint name="target_x" type="slide" axis="1 0 0"/>
      <joint name="target_z" type="slide" axis="0 0 1"/>
      <inertial pos="0 0 0" mass="0.2" diaginertia="0.001 0.001 0.001"/>
    </body>
    <body name="link1">
      <joint name="q1" type="hinge" axis="0 -1 0"/>
      <inertial pos="0.25 0 0" mass="1.0" diaginertia="0.25 0.25 0.25"/>
      <body name="link2" pos="0.5 0 0">
        <joint name="q2" type="hinge" axis="0 -1 0"/>
        <inertial pos="0.25 0 0" mass="1.0" diaginertia="0.25 0.25 0.25"/>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="u1" joint="q1"/>
    <motor name="u2" joint="q2"/>
  </actuator>
</mujoco>
