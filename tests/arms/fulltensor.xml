<!-- Table I masses and lengths with full inertia tensors (products of inertia). -->
<mujoco model="fulltensor">
  <compiler angle="radian" inertiafromgeom="false" autolimits="true"/>
  <option timestep="0.001" integrator="RK4" gravity="0 0 -9.81">
    <flag contact="disable"/>
  </option>
  <worldbody>
    <body name="link1">
      <joint name="q1" type="hinge" axis="0 -1 0"/>
      <inertial pos="0.25 0 0" mass="1.0" fullinertia="0.3 0.25 0.2 0.01 0.02 0.03"/>
      <body name="link2" pos="0.5 0 0">
        <joint name="q2" type="hinge" axis="0 -1 0"/>
        <inertial pos="0.25 0 0" mass="1.0" fullinertia="0.2 0.22 0.3 -0.02 0.01 0.015"/>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="u1" joint="q1"/>
    <motor name="u2" joint="q2"/>
  </actuator>
</mujoco>
