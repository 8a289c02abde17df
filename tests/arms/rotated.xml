<!-- Table I with link frames rotated by 90 degrees (the joint axis is each body's z) and the
     centres of mass 0.026 m along the joint axis, which planar motion does not see. -->
<mujoco model="rotated">
  <compiler angle="radian" inertiafromgeom="false" autolimits="true"/>
  <option timestep="0.001" integrator="RK4" gravity="0 0 -9.81">
    <flag contact="disable"/>
  </option>
  <worldbody>
    <body name="link1" quat="0.7071067811865476 0.7071067811865476 0 0">
      <joint name="q1" type="hinge" axis="0 0 1"/>
      <inertial pos="0.25 0 0.026" mass="1.0" diaginertia="0.25 0.25 0.25"/>
      <body name="link2" pos="0.5 0 0" quat="0.7071067811865476 0 0 0.7071067811865476">
        <joint name="q2" type="hinge" axis="0 0 1"/>
        <inertial pos="0 -0.25 0.026" mass="1.0" diaginertia="0.25 0.25 0.25"/>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="u1" joint="q1"/>
    <motor name="u2" joint="q2"/>
  </actuator>
</mujoco>
