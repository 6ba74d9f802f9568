<!--
  An OV-RUF opponent: a 0.1 m radius cylinder (an F180 robot's footprint),
  driven in the plane by servos that track a commanded path.

  Joints: slide x, slide y and a passive hinge about z. The slides are measured
  from the body's home position (where ovruf/world.py attaches this file, with
  each slide's ref set to that home's coordinate), so qpos of x and y are the
  opponent's field coordinates.

  Servos, per axis: an integrated-velocity servo "_pos" (ctrl: the setpoint's
  velocity; activation: the position setpoint p*, pulled at kp) and a velocity
  servo "_vel" (ctrl: the target velocity v*, kv), so the force is
  kp (p* - q) + kv (v* - qdot). ovruf/world.py writes p* into the activation
  at every control step, and the setpoint then moves on at v* between steps:
  with v* the path's mean velocity over the coming step, the setpoint is on
  the path at every control step and within a chord of it between. kp = 5000 N/m and kv = 200 N s/m on 2 kg: natural frequency 50 rad/s,
  critically damped. The joint's actuatorfrcrange caps the sum at 100 N: ten
  times what the robot's wheels can push with, so the opponent holds its path
  against a pushing robot, but a hard hit still moves it.

  Collisions: contype 2, conaffinity 1. Opponents touch the robot and the
  walls (contype 1) but not each other: their paths are drawn independently
  and may cross, and every method must meet the same opponents.

  The cylinder floats 0.01 m above the floor and has no joint in z: it has no
  floor contact and so no floor drag; gravity does no work on it.

  Units: metres, kilograms, seconds, radians, newtons.
-->
<mujoco model="ovruf_opponent">
  <compiler angle="radian" autolimits="true"/>

  <option timestep="0.002" integrator="implicitfast" cone="elliptic"/>

  <default>
    <default class="opponent">
      <!-- 100 N force cap per axis; no passive damping on the slides (the
           servos supply it). -->
      <joint type="slide" actuatorfrcrange="-100 100"/>
      <default class="opponent_visual">
        <geom contype="0" conaffinity="0" group="2" mass="0"/>
      </default>
    </default>
  </default>

  <worldbody>
    <body name="opponent" pos="0 0 0.08" childclass="opponent">
      <joint name="x" axis="1 0 0"/>
      <joint name="y" axis="0 1 0"/>
      <!-- Free yaw, lightly damped (0.01 N m s/rad) so a glancing hit does
           not leave it spinning; unactuated ("0 0": no force cap). -->
      <joint name="yaw" type="hinge" axis="0 0 1" damping="0.01" actuatorfrcrange="0 0"/>
      <!-- Body: 0.1 m radius, 0.14 m tall (0.01 m to 0.15 m above the
           floor), 2.0 kg. -->
      <geom name="body" type="cylinder" size="0.1 0.07" mass="2.0" contype="2" conaffinity="1"
        friction="0.5 0.005 0.0001" rgba="0.85 0.2 0.15 1"/>
      <geom name="lid" class="opponent_visual" type="cylinder" size="0.06 0.001" pos="0 0 0.0705"
        rgba="1 0.9 0.9 1"/>
    </body>
  </worldbody>

  <actuator>
    <!-- Integrated-velocity servos: ctrl is the setpoint's velocity (m/s),
         the activation the position setpoint (m, within the walls), pulled
         at 5000 N/m. -->
    <intvelocity name="x_pos" joint="x" kp="5000" ctrlrange="-2 2" actrange="-2.5 2.5"/>
    <intvelocity name="y_pos" joint="y" kp="5000" ctrlrange="-2 2" actrange="-2 2"/>
    <!-- Velocity servos: ctrl is the target velocity (m/s), 200 N s/m. -->
    <velocity name="x_vel" joint="x" kv="200" ctrlrange="-2 2"/>
    <velocity name="y_vel" joint="y" kv="200" ctrlrange="-2 2"/>
  </actuator>
</mujoco>
