<!-- The first real-arm case of issue 18, written here in the way such files are published: a
     system-identified two-link test bench. A fixed base body (with mass, turned 0.35 rad about
     the vertical) between the world and the first link; link frames rotated by 90 degrees so
     each joint turns about body z; link 1's centre of mass 0.128 m along the link and 0.026 m
     along the joint axis (and 4 mm across); the motor of joint 2 a welded body on link 1 at the
     elbow, in a frame of its own; full inertia tensors; armature, viscous and dry friction; and
     position servos listed in reverse joint order (actuator 0 drives joint 2). -->
<mujoco model="sysid_bench">
  <compiler angle="radian" inertiafromgeom="false" autolimits="true"/>
  <option timestep="0.001" integrator="RK4" gravity="0 0 -9.81">
    <flag contact="disable"/>
  </option>
  <worldbody>
    <body name="base" pos="0.1 -0.2 0.3" quat="0.9848077530122081 0 0 0.17364817766693033">
      <inertial pos="0 0 -0.1" mass="5.0" diaginertia="0.05 0.05 0.03"/>
      <body name="link1" quat="0.7071067811865476 0.7071067811865476 0 0">
        <joint name="R1" type="hinge" axis="0 0 1" armature="0.011" damping="0.05" frictionloss="0.03"/>
        <inertial pos="0.128 0.004 0.026" mass="1.12" fullinertia="0.0021 0.0112 0.0105 0.0003 -0.0002 0.0001"/>
        <body name="motor2" pos="0.3 0.002 0.045" quat="0.9238795325112867 0.3826834323650898 0 0">
          <inertial pos="0.005 0 -0.01" mass="0.35" fullinertia="0.0004 0.0003 0.0002 0.00001 0 0.00002"/>
        </body>
        <body name="link2" pos="0.3 0 0.052">
          <joint name="R2" type="hinge" axis="0 0 1" armature="0.006" damping="0.02" frictionloss="0.015"/>
          <inertial pos="0.095 -0.003 0.018" mass="0.54" fullinertia="0.0009 0.0041 0.0038 -0.0001 0.00005 0.00002"/>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <position name="servo_R2" joint="R2" kp="30" kv="1"/>
    <position name="servo_R1" joint="R1" kp="60" kv="2"/>
  </actuator>
</mujoco>
