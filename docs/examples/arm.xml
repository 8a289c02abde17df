<!-- A team's two-link arm, drawn in arekf-bench's frames: Table I but for link 2
     (m2 = 2.0 kg, I2 = 0.2 kg m^2, its centre of mass 0.3 m along it) and link 1's length
     (l1 = 0.6 m). Used by docs/check.md: arm.toml pins these numbers. -->
<mujoco model="team_arm">
  <compiler angle="radian" inertiafromgeom="false" autolimits="true"/>
  <option timestep="0.001" integrator="RK4" gravity="0 0 -9.81">
    <flag contact="disable"/>
  </option>
  <worldbody>
    <body name="link1" pos="0 0 0">
      <joint name="q1" type="hinge" axis="0 -1 0"/>
      <inertial pos="0.25 0 0" mass="1.0" diaginertia="0.25 0.25 0.25"/>
      <body name="link2" pos="0.6 0 0">
        <joint name="q2" type="hinge" axis="0 -1 0"/>
        <inertial pos="0.3 0 0" mass="2.0" diaginertia="0.2 0.2 0.2"/>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="u1" joint="q1" gear="1"/>
    <motor name="u2" joint="q2" gear="1"/>
  </actuator>
</mujoco>
