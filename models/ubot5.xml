<!--
  A uBot-5-like balancing mobile manipulator: a chassis on two coaxial cylinder wheels, a
  trunk on a (locked) rotation joint, two arms with a shoulder pitch joint and a (locked)
  elbow each, an IMU site on the chassis. About 19 kg and 0.71 m tall.
  Parameters, their sources and reasons: docs/robot.md. Units: m, kg, s, rad.

  Frames: x forward, y left, z up. The chassis origin is the wheel axle midpoint, so the
  free joint's position is the axle position and a pitch rotation leaves the wheels in place.
  The ramp is made by rotating gravity (the slope knob slope_deg of plants/ubot5.json); the
  floor plane is then the ramp surface and x runs along it.

  The names below are read by plants/ubot5.json: joints root, wheel_left, wheel_right,
  trunk_yaw, shoulder_left, shoulder_right, elbow_left, elbow_right; bodies chassis,
  wheel_left, wheel_right; actuators wheel_left_motor, wheel_right_motor,
  shoulder_{left,right}_{pos,vel}; geom floor.
-->
<mujoco model="ubot5">
  <compiler angle="radian" autolimits="true"/>

  <!-- Euler at 2 ms; elliptic cones with impratio 10 make the wheels roll without slip. -->
  <option timestep="0.002" integrator="Euler" cone="elliptic" impratio="10"
          noslip_iterations="0" gravity="0 0 -9.81"/>

  <size nconmax="50" njmax="200"/>

  <visual>
    <global offwidth="640" offheight="480"/>
    <quality shadowsize="0"/>
  </visual>

  <default>
    <!-- No geom collides by type and affinity: the contacts are the explicit floor pairs
         below, which spares MuJoCo's broad phase (7 % of the closed loop's instructions). -->
    <geom contype="0" conaffinity="0" condim="3" friction="1 0.005 0.0001"
          rgba="0.75 0.75 0.8 1"/>
    <joint damping="0" armature="0"/>
    <pair condim="3" friction="1 1 0.005 0.0001 0.0001"/>
  </default>

  <asset>
    <texture name="grid" type="2d" builtin="checker" width="512" height="512"
             rgb1="0.35 0.4 0.45" rgb2="0.5 0.55 0.6"/>
    <material name="grid" texture="grid" texrepeat="8 8" reflectance="0"/>
  </asset>

  <worldbody>
    <light name="sun" pos="0 0 4" dir="0 0 -1" directional="true" castshadow="false"/>
    <geom name="floor" type="plane" size="50 50 0.1" material="grid"
          condim="3" friction="1 0.005 0.0001"/>

    <body name="chassis" pos="0 0 0.1">
      <freejoint name="root"/>
      <!-- Drive unit: motors, batteries and electronics low between the wheels. -->
      <geom name="chassis" type="box" size="0.08 0.1 0.06" pos="0 0 0.03" mass="8.2"
            rgba="0.25 0.25 0.3 1"/>
      <site name="imu" pos="0 0 0.03" size="0.01"/>

      <body name="wheel_left" pos="0 0.13 0">
        <joint name="wheel_left" type="hinge" axis="0 1 0" armature="0.005"/>
        <geom name="wheel_left" type="cylinder" size="0.1 0.02" euler="1.5707963267948966 0 0"
              mass="1.0" rgba="0.1 0.1 0.1 1"/>
      </body>
      <body name="wheel_right" pos="0 -0.13 0">
        <joint name="wheel_right" type="hinge" axis="0 1 0" armature="0.005"/>
        <geom name="wheel_right" type="cylinder" size="0.1 0.02" euler="1.5707963267948966 0 0"
              mass="1.0" rgba="0.1 0.1 0.1 1"/>
      </body>

      <body name="trunk" pos="0 0 0.1">
        <joint name="trunk_yaw" type="hinge" axis="0 0 1" range="-1.57 1.57" damping="1"/>
        <geom name="trunk" type="box" size="0.07 0.1 0.2" pos="0 0 0.2" mass="5.0"/>
        <geom name="head" type="sphere" size="0.06" pos="0 0 0.45" mass="1.0"
              rgba="0.9 0.6 0.2 1"/>

        <body name="arm_left" pos="0 0.2 0.35">
          <joint name="shoulder_left" type="hinge" axis="0 -1 0" range="-1.5 2.5" damping="0.05"/>
          <geom name="upper_arm_left" type="capsule" fromto="0 0 0 0 0 -0.2" size="0.03"
                mass="0.8"/>
          <body name="forearm_left" pos="0 0 -0.2">
            <joint name="elbow_left" type="hinge" axis="0 -1 0" range="-0.1 2.4" damping="0.5"/>
            <geom name="forearm_left" type="capsule" fromto="0 0 0 0 0 -0.2" size="0.025"
                  mass="0.6"/>
          </body>
        </body>
        <body name="arm_right" pos="0 -0.2 0.35">
          <joint name="shoulder_right" type="hinge" axis="0 -1 0" range="-1.5 2.5" damping="0.05"/>
          <geom name="upper_arm_right" type="capsule" fromto="0 0 0 0 0 -0.2" size="0.03"
                mass="0.8"/>
          <body name="forearm_right" pos="0 0 -0.2">
            <joint name="elbow_right" type="hinge" axis="0 -1 0" range="-0.1 2.4" damping="0.5"/>
            <geom name="forearm_right" type="capsule" fromto="0 0 0 0 0 -0.2" size="0.025"
                  mass="0.6"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <!-- Robot geoms touch only the floor, with the geoms' own condim and friction (a geom
       added to the robot needs its pair here, or it passes through the floor). -->
  <contact>
    <pair geom1="floor" geom2="chassis"/>
    <pair geom1="floor" geom2="wheel_left"/>
    <pair geom1="floor" geom2="wheel_right"/>
    <pair geom1="floor" geom2="trunk"/>
    <pair geom1="floor" geom2="head"/>
    <pair geom1="floor" geom2="upper_arm_left"/>
    <pair geom1="floor" geom2="forearm_left"/>
    <pair geom1="floor" geom2="upper_arm_right"/>
    <pair geom1="floor" geom2="forearm_right"/>
  </contact>

  <!-- Joints that stay fixed: the trunk rotation and the elbows, held at 0 rad. -->
  <equality>
    <joint name="lock_trunk_yaw" joint1="trunk_yaw" polycoef="0 0 0 0 0" solref="0.004 1" solimp="0.99 0.999 0.001"/>
    <joint name="lock_elbow_left" joint1="elbow_left" polycoef="0 0 0 0 0" solref="0.004 1" solimp="0.99 0.999 0.001"/>
    <joint name="lock_elbow_right" joint1="elbow_right" polycoef="0 0 0 0 0" solref="0.004 1" solimp="0.99 0.999 0.001"/>
  </equality>

  <actuator>
    <!-- Wheel hub motors, torque in N m (commanded by the LQR). -->
    <motor name="wheel_left_motor" joint="wheel_left" ctrlrange="-12 12"/>
    <motor name="wheel_right_motor" joint="wheel_right" ctrlrange="-12 12"/>
    <!-- Shoulder servo: position term on the integrated reference plus velocity term on the
         reference itself, torque limited to 20 N m. -->
    <position name="shoulder_left_pos" joint="shoulder_left" kp="100" ctrlrange="-1.5 2.5"
              forcerange="-20 20"/>
    <position name="shoulder_right_pos" joint="shoulder_right" kp="100" ctrlrange="-1.5 2.5"
              forcerange="-20 20"/>
    <velocity name="shoulder_left_vel" joint="shoulder_left" kv="5" ctrlrange="-3 3"
              forcerange="-20 20"/>
    <velocity name="shoulder_right_vel" joint="shoulder_right" kv="5" ctrlrange="-3 3"
              forcerange="-20 20"/>
  </actuator>
</mujoco>
