<!-- Planar biped of seed 003 (Alemayoh et al., Sensors 2023, sec. 3.3, Fig. 7) for robot.biped_sim.
     Base: box 0.02 m high x 0.075 m wide (y) x 0.03 m deep (x), 0.75 kg, two DOF (slide x, slide z;
     no pitch). Per leg a hip and a knee hinge about +y; four links, capsules r = 0.02 m, 0.2 m long,
     0.25 kg each (total 1.75 kg). The foot is the lower end of the shank capsule (a half sphere,
     r = 0.02 m) touching the floor plane. Angles in degrees.
     Sign: a hinge about +y turns a leg hanging along -z backwards for a positive angle, so
     hip flexion (thigh forward) = -hip angle and knee flexion (shank back) = +knee angle
     (processors/biped_model.py maps flexion <-> MuJoCo angles in one place).
     Ranges: hip -120..45 deg (flexion 120 .. extension 45), knee 0..150 deg (flexion).
     Torque limits: 12 N m per joint (actuator ctrlrange; the controllers clip to it).
     Standing height: base centre 0.01 + 0.2 + 0.2 + 0.02 = 0.43 m above the floor; base_z has
     ref="0.43" so its qpos is the base centre's height over the floor. -->
<mujoco model="biped_seed003">
  <compiler angle="degree" autolimits="true"/>
  <option timestep="0.001" gravity="0 0 -9.81" integrator="implicitfast" cone="elliptic"/>
  <default>
    <joint damping="0.0" armature="0.0"/>
    <geom contype="0" conaffinity="0" condim="3" friction="1.0 0.005 0.0001" solref="0.004 1" rgba="0.75 0.75 0.8 1"/>
    <motor ctrlrange="-12 12" ctrllimited="true"/>
  </default>
  <worldbody>
    <light pos="0 -2 3" dir="0 2 -3"/>
    <geom name="floor" type="plane" size="50 1 0.1" rgba="0.3 0.3 0.3 1" contype="1" conaffinity="1"/>
    <body name="base" pos="0 0 0.43">
      <joint name="base_x" type="slide" axis="1 0 0"/>
      <joint name="base_z" type="slide" axis="0 0 1" ref="0.43"/>
      <geom name="base" type="box" size="0.015 0.0375 0.01" mass="0.75" rgba="0.35 0.55 0.85 1"/>
      <body name="right_thigh" pos="0 -0.025 -0.01">
        <joint name="right_hip" type="hinge" axis="0 1 0" range="-120 45"/>
        <geom name="right_thigh" type="capsule" fromto="0 0 0 0 0 -0.2" size="0.02" mass="0.25"/>
        <body name="right_shank" pos="0 0 -0.2">
          <joint name="right_knee" type="hinge" axis="0 1 0" range="0 150"/>
          <geom name="right_shank" type="capsule" fromto="0 0 0 0 0 -0.2" size="0.02" mass="0.25"
                contype="2" conaffinity="1" rgba="0.85 0.45 0.35 1"/>
          <site name="right_foot" pos="0 0 -0.2" size="0.005"/>
        </body>
      </body>
      <body name="left_thigh" pos="0 0.025 -0.01">
        <joint name="left_hip" type="hinge" axis="0 1 0" range="-120 45"/>
        <geom name="left_thigh" type="capsule" fromto="0 0 0 0 0 -0.2" size="0.02" mass="0.25"/>
        <body name="left_shank" pos="0 0 -0.2">
          <joint name="left_knee" type="hinge" axis="0 1 0" range="0 150"/>
          <geom name="left_shank" type="capsule" fromto="0 0 0 0 0 -0.2" size="0.02" mass="0.25"
                contype="2" conaffinity="1" rgba="0.35 0.75 0.45 1"/>
          <site name="left_foot" pos="0 0 -0.2" size="0.005"/>
        </body>
      </body>
    </body>
  </worldbody>
  <custom>
    <!-- published joint value = sign * hinge angle (flexion positive); the viewer reads these -->
    <numeric name="flexion_sign_right_hip" data="-1"/>
    <numeric name="flexion_sign_right_knee" data="1"/>
    <numeric name="flexion_sign_left_hip" data="-1"/>
    <numeric name="flexion_sign_left_knee" data="1"/>
  </custom>
  <actuator>
    <motor name="right_hip" joint="right_hip"/>
    <motor name="right_knee" joint="right_knee"/>
    <motor name="left_hip" joint="left_hip"/>
    <motor name="left_knee" joint="left_knee"/>
  </actuator>
</mujoco>
