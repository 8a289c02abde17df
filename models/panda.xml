<!--
  Franka Emika Panda (7 hinge joints, no gripper) for arekf-bench, stripped to its dynamics.
  Built into the library as arekf_bench::plant::PANDA_MODEL; docs/arms.md.

  Source: the PyPI package robosuite 1.5.2 (robosuite-1.5.2-py3-none-any.whl,
  sha256 b9e02df55de8949739de6ba1d196d2ba59cf33c51a76efcfbe5c2f73cdcf99ce),
  file robosuite/models/assets/robots/panda/robot.xml
  (sha256 67f62e98681d2ae0d5c50352105492b0041bcc9b9502e83fed02823195338c90).
  License: MIT, robosuite's; the notice is models/LICENSE-robosuite.
  Modified by arekf-bench with scripts/strip-arm (which re-makes this file). Removed: every
  geom (58, all meshes), mesh (58) and material (50), the asset list left
  empty, the XML declaration and the source's comments. Added: <option> with timestep 2 ms
  and MuJoCo's Euler integrator (robosuite's world sets that step; the file sets none), gravity
  left at MuJoCo's default, contacts off; and the keyframe `home`, robosuite's start pose
  init_qpos from robosuite/models/robots/manipulators/panda_robot.py:
  (0, np.pi / 16.0, 0.0, -np.pi / 2.0 - np.pi / 3.0, 0.0, np.pi - 0.2, np.pi / 4).
  Every body has an explicit inertial, so the geoms never carried mass: the mass matrix, bias
  and passive forces equal the source's (tests/panda.rs, fixture tests/arms/panda_dynamics.json).
  Everything else is the source's text: round-mass inertials with isotropic tensors (not
  identified ones), joint ranges, damping, no armature, torque motors +-80 / +-12 N m.
  robosuite adds, in Python and not in this file, armature 5/i and frictionloss 0.1 on joint i.
-->
<mujoco model="panda">
  <compiler angle="radian"/>
  <option timestep="0.002" integrator="Euler">
    <flag contact="disable"/>
  </option>
  <actuator>
    <motor ctrllimited="true" ctrlrange="-80.0 80.0" joint="joint1" name="torq_j1"/>
    <motor ctrllimited="true" ctrlrange="-80.0 80.0" joint="joint2" name="torq_j2"/>
    <motor ctrllimited="true" ctrlrange="-80.0 80.0" joint="joint3" name="torq_j3"/>
    <motor ctrllimited="true" ctrlrange="-80.0 80.0" joint="joint4" name="torq_j4"/>
    <motor ctrllimited="true" ctrlrange="-80.0 80.0" joint="joint5" name="torq_j5"/>
    <motor ctrllimited="true" ctrlrange="-12.0 12.0" joint="joint6" name="torq_j6"/>
    <motor ctrllimited="true" ctrlrange="-12.0 12.0" joint="joint7" name="torq_j7"/>
  </actuator>
  <worldbody>
    <body name="base" pos="0 0 0">
      <camera mode="fixed" name="robotview" pos="1.0 0 0.4" quat="0.653 0.271 0.271 0.653"/>
      <inertial diaginertia="0 0 0" mass="0" pos="0 0 0"/>
      <body name="link0" pos="0 0 0">
        <site name="right_center" pos="0 0 0" size="0.01" rgba="1 0.3 0.3 1" group="2"/>
        <inertial pos="0 0 0.05" mass="4" diaginertia="0.4 0.4 0.4"/>
        <body name="link1" pos="0 0 0.333">
          <inertial pos="0 0 -0.07" mass="3" diaginertia="0.3 0.3 0.3"/>
          <joint name="joint1" pos="0 0 0" axis="0 0 1" limited="true" range="-2.8973 2.8973" damping="0.1"/>
          <body name="link2" pos="0 0 0" quat="0.707107 -0.707107 0 0">
            <inertial pos="0 -0.1 0" mass="3" diaginertia="0.3 0.3 0.3"/>
            <joint name="joint2" pos="0 0 0" axis="0 0 1" limited="true" range="-1.7628 1.7628" damping="0.1"/>
            <body name="link3" pos="0 -0.316 0" quat="0.707107 0.707107 0 0">
              <inertial pos="0.04 0 -0.05" mass="2" diaginertia="0.2 0.2 0.2"/>
              <joint name="joint3" pos="0 0 0" axis="0 0 1" limited="true" range="-2.8973 2.8973" damping="0.1"/>
              <body name="link4" pos="0.0825 0 0" quat="0.707107 0.707107 0 0">
                <inertial pos="-0.04 0.05 0" mass="2" diaginertia="0.2 0.2 0.2"/>
                <joint name="joint4" pos="0 0 0" axis="0 0 1" limited="true" range="-3.0718 -0.0698" damping="0.1"/>
                <body name="link5" pos="-0.0825 0.384 0" quat="0.707107 -0.707107 0 0">
                  <inertial pos="0 0 -0.15" mass="2" diaginertia="0.2 0.2 0.2"/>
                  <joint name="joint5" pos="0 0 0" axis="0 0 1" limited="true" range="-2.8973 2.8973" damping="0.1"/>
                  <body name="link6" pos="0 0 0" quat="0.707107 0.707107 0 0">
                    <inertial pos="0.06 0 0" mass="1.5" diaginertia="0.1 0.1 0.1"/>
                    <joint name="joint6" pos="0 0 0" axis="0 0 1" limited="true" range="-0.0175 3.7525" damping="0.01"/>
                    <body name="link7" pos="0.088 0 0" quat="0.707107 0.707107 0 0">
                      <inertial pos="0 0 0.08" mass="0.5" diaginertia="0.05 0.05 0.05"/>
                      <joint name="joint7" pos="0 0 0" axis="0 0 1" limited="true" range="-2.8973 2.8973" damping="0.01"/>
                      <body name="right_hand" pos="0 0 0.1065" quat="0.924 0 0 -0.383">
                        <inertial pos="0 0 0" mass="0.5" diaginertia="0.05 0.05 0.05"/>
                        <camera mode="fixed" name="eye_in_hand" pos="0.05 0 0" quat="0 0.707108 0.707108 0" fovy="75"/>
                      </body>
                    </body>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <keyframe>
    <key name="home" qpos="0 0.19634954084936207 0 -2.617993877991494 0 2.941592653589793 0.7853981633974483"/>
  </keyframe>
</mujoco>
