<!-- 25-DOF humanoid for kinematic playback of robot.retarget (profiles.humanoid25 in
     humanoid.toml: the same joint names and limits). Links are in the BVH's y-up frame
     under a base turned into MuJoCo's z-up world. Bend joints (elbows, knees) use
     seed 001's Omega: 180 deg = straight limb, hence ref="180". Angles in degrees. -->
<mujoco model="humanoid25">
  <compiler angle="degree"/>
  <option gravity="0 0 0"/>
  <default>
    <joint type="hinge" limited="true" damping="1"/>
    <geom type="capsule" size="0.025" rgba="0.7 0.7 0.75 1" contype="0" conaffinity="0"/>
  </default>
  <worldbody>
    <light pos="0 -2 3" dir="0 2 -3"/>
    <geom name="floor" type="plane" size="2 2 0.1" rgba="0.3 0.3 0.3 1"/>
    <body name="base" pos="0 0 0" euler="90 0 0">
      <body name="pelvis" pos="0 0.5 0">
        <geom name="pelvis" fromto="-0.07 0 0 0.07 0 0"/>
        <body name="torso" pos="0 0 0">
          <geom name="torso" fromto="0 0 0 0 0.3 0" size="0.05"/>
          <body name="head" pos="0 0.33 0">
            <joint name="neck_roll" axis="0 0 1" range="-40 40"/>
            <joint name="neck_yaw" axis="0 1 0" range="-80 80"/>
            <joint name="neck_pitch" axis="1 0 0" range="-60 60"/>
            <geom name="head" type="sphere" pos="0 0.08 0" size="0.07"/>
          </body>
          <body name="l_upper_arm" pos="0.12 0.28 0">
            <joint name="l_shoulder_roll" axis="0 0 1" range="-100 100"/>
            <joint name="l_shoulder_yaw" axis="0 1 0" range="-120 120"/>
            <geom name="l_upper_arm" fromto="0 0 0 0.15 0 0"/>
            <body name="l_forearm" pos="0.15 0 0">
              <joint name="l_elbow_bend" axis="0 1 0" range="20 180" ref="180"/>
              <joint name="l_elbow_twist" axis="1 0 0" range="-90 90"/>
              <geom name="l_forearm" fromto="0 0 0 0.13 0 0"/>
              <body name="l_hand" pos="0.13 0 0">
                <joint name="l_wrist" axis="0 0 1" range="-70 70"/>
                <geom name="l_hand" type="box" pos="0.03 0 0" size="0.03 0.01 0.02"/>
              </body>
            </body>
          </body>
          <body name="r_upper_arm" pos="-0.12 0.28 0">
            <joint name="r_shoulder_roll" axis="0 0 1" range="-100 100"/>
            <joint name="r_shoulder_yaw" axis="0 1 0" range="-120 120"/>
            <geom name="r_upper_arm" fromto="0 0 0 -0.15 0 0"/>
            <body name="r_forearm" pos="-0.15 0 0">
              <joint name="r_elbow_bend" axis="0 1 0" range="20 180" ref="180"/>
              <joint name="r_elbow_twist" axis="1 0 0" range="-90 90"/>
              <geom name="r_forearm" fromto="0 0 0 -0.13 0 0"/>
              <body name="r_hand" pos="-0.13 0 0">
                <joint name="r_wrist" axis="0 0 1" range="-70 70"/>
                <geom name="r_hand" type="box" pos="-0.03 0 0" size="0.03 0.01 0.02"/>
              </body>
            </body>
          </body>
        </body>
        <body name="l_thigh" pos="0.07 -0.02 0">
          <joint name="l_hip_roll" axis="0 0 1" range="-45 45"/>
          <joint name="l_hip_yaw" axis="0 1 0" range="-45 45"/>
          <joint name="l_hip_pitch" axis="1 0 0" range="-110 110"/>
          <geom name="l_thigh" fromto="0 0 0 0 -0.22 0"/>
          <body name="l_shin" pos="0 -0.22 0">
            <joint name="l_knee_bend" axis="1 0 0" range="30 180" ref="180"/>
            <geom name="l_shin" fromto="0 0 0 0 -0.22 0"/>
            <body name="l_foot" pos="0 -0.22 0">
              <joint name="l_ankle_pitch" axis="1 0 0" range="-50 50"/>
              <joint name="l_ankle_roll" axis="0 0 1" range="-30 30"/>
              <geom name="l_foot" type="box" pos="0 -0.02 0.04" size="0.03 0.01 0.06"/>
            </body>
          </body>
        </body>
        <body name="r_thigh" pos="-0.07 -0.02 0">
          <joint name="r_hip_roll" axis="0 0 1" range="-45 45"/>
          <joint name="r_hip_yaw" axis="0 1 0" range="-45 45"/>
          <joint name="r_hip_pitch" axis="1 0 0" range="-110 110"/>
          <geom name="r_thigh" fromto="0 0 0 0 -0.22 0"/>
          <body name="r_shin" pos="0 -0.22 0">
            <joint name="r_knee_bend" axis="1 0 0" range="30 180" ref="180"/>
            <geom name="r_shin" fromto="0 0 0 0 -0.22 0"/>
            <body name="r_foot" pos="0 -0.22 0">
              <joint name="r_ankle_pitch" axis="1 0 0" range="-50 50"/>
              <joint name="r_ankle_roll" axis="0 0 1" range="-30 30"/>
              <geom name="r_foot" type="box" pos="0 -0.02 0.04" size="0.03 0.01 0.06"/>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>
