<!-- all.xml with plain motors instead of servos (gear -1 and 50, in reverse joint order) and
     without dry friction, so the analytic model holds all of it: an uncoupled target with
     slide joints declared first, a fixed tilted base with mass, rotated link frames, joint 2's
     axis reversed, joint refs, centres of mass off the link lines, full tensors, a welded
     fingertip, armature and damping. -->
<mujoco model="all_motors">
  <compiler angle="radian" inertiafromgeom="false" autolimits="true"/>
  <option timestep="0.002" integrator="RK4" gravity="0 0 -9.81">
    <flag contact="disable"/>
  </option>
  <worldbody>
    <body name="target" pos="0.4 0.3 0.1">
      <joint name="target_x" type="slide" axis="1 0 0"/>
      <joint name="target_y" type="slide" axis="0 1 0"/>
      <inertial pos="0 0 0" mass="0.05" diaginertia="1e-4 1e-4 1e-4"/>
    </body>
    <body name="pedestal" pos="0 0 0.4" quat="0.9848077530122081 0.17364817766693033 0 0">
      <inertial pos="0 0 -0.2" mass="3.0" diaginertia="0.05 0.05 0.02"/>
      <body name="upper" pos="0 0 0.05" quat="0.7071067811865476 0.7071067811865476 0 0">
        <joint name="R1" type="hinge" axis="0 0 1" ref="0.1" armature="0.02" damping="0.3"/>
        <inertial pos="0.128 0.011 0.026" mass="0.9" fullinertia="0.004 0.03 0.031 0.001 -0.0005 0.0002"/>
        <body name="fore" pos="0.3 0.02 0.04" quat="0.9238795325112867 0 0 0.3826834323650898">
          <joint name="R2" type="hinge" axis="0 0 -1" ref="-0.4" armature="0.01" damping="0.1"/>
          <inertial pos="0.1 -0.02 0.01" mass="0.6" fullinertia="0.002 0.012 0.013 0.0004 0.0001 -0.0003"/>
          <body name="tip" pos="0.22 0.01 -0.01" quat="0.8 0.6 0 0">
            <inertial pos="0.01 0.005 0" mass="0.08" fullinertia="2e-5 3e-5 4e-5 1e-6 0 2e-6"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="m_R2" joint="R2" gear="-1"/>
    <motor name="m_R1" joint="R1" gear="50"/>
  </actuator>
</mujoco>
