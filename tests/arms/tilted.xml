<!-- Table I in a plane tilted 30 degrees about x by a base body: in-plane gravity 9.81 cos 30. -->
<mujoco model="tilted">
  <compiler angle="radian" inertiafromgeom="false" autolimits="true"/>
  <option timestep="0.001" integrator="RK4" gravity="0 0 -9.81">
    <flag contact="disable"/>
  </option>
  <worldbody>
    <body name="tilt" quat="0.9659258262890683 0.25881904510252074 0 0">
      <body name="link1">
        <joint name="q1" type="hinge" axis="0 -1 0"/>
        <inertial pos="0.25 0 0" mass="1.0" diaginertia="0.25 0.25 0.25"/>
        <body name="link2" pos="0.5 0 0">
          <joint name="q2" type="hinge" axis="0 -1 0"/>
          <inertial pos="0.25 0 0" mass="1.0" diaginertia="0.25 0.25 0.25"/>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="u1" joint="q1"/>
    <motor name="u2" joint="q2"/>
  </actuator>
</mujoco>
