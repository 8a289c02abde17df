<!-- Table I drawn at joint readings ref = 0.3 and -0.2 rad (the arm as drawn is q = ref). -->
<mujoco model="joint_ref">
  <compiler angle="radian" inertiafromgeom="false" autolimits="true"/>
  <option timestep="0.001" integrator="RK4" gravity="0 0 -9.81">
    <flag contact="disable"/>
  </option>
  <worldbody>
    <body name="link1">
      <joint name="q1" type="hinge" axis="0 -1 0" ref="0.3"/>
      <inertial pos="0.25 0 0" mass="1.0" diaginertia="0.25 0.25 0.25"/>
      <body name="link2" pos="0.5 0 0">
        <joint name="q2" type="hinge" axis="0 -1 0" ref="-0.2"/>
        <inertial pos="0.25 0 0" mass="1.0" diaginertia="0.25 0.25 0.25"/>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="u1" joint="q1"/>
    <motor name="u2" joint="q2"/>
  </actuator>
</mujoco>
