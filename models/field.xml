<!--
  OV-RUF field: a 5 m x 4 m RoboCup F180-style field centred on the origin,
  x in [-2.5, 2.5] m, y in [-2, 2] m, with four walls whose inner faces lie on
  the field boundary. The robot and the opponents are attached to this file
  with MjSpec.attach (ovruf/world.py); nothing here moves.

  Units: metres, kilograms, seconds, radians.
-->
<mujoco model="ovruf_field">
  <compiler angle="radian" autolimits="true"/>

  <!-- 2 ms physics step (docs/protocol.md); implicitfast handles the opponents'
       velocity servos and the wheels' damping implicitly; elliptic cones give
       isotropic wheel friction. -->
  <option timestep="0.002" integrator="implicitfast" cone="elliptic"/>

  <visual>
    <!-- Offscreen buffer for 1920 x 1080 video; 1088 so a frame of a multiple
         of 16 rows fits too. -->
    <global offwidth="1920" offheight="1088" azimuth="90" elevation="-60"/>
    <quality shadowsize="4096"/>
    <headlight ambient="0.3 0.3 0.3" diffuse="0.5 0.5 0.5" specular="0 0 0"/>
  </visual>

  <asset>
    <texture name="skybox" type="skybox" builtin="gradient" rgb1="0.3 0.4 0.5" rgb2="0 0 0"
      width="512" height="512"/>
    <texture name="turf" type="2d" builtin="checker" rgb1="0.13 0.45 0.17" rgb2="0.11 0.41 0.15"
      width="512" height="512"/>
    <material name="turf" texture="turf" texrepeat="10 8" reflectance="0.05"/>
    <material name="wall" rgba="0.25 0.25 0.28 1"/>
    <material name="line" rgba="0.95 0.95 0.95 1"/>
  </asset>

  <default>
    <default class="wall">
      <!-- Walls are 0.1 m high and 0.05 m thick (half sizes below). -->
      <geom type="box" material="wall" friction="0.5 0.005 0.0001"/>
    </default>
    <default class="line">
      <!-- Markings: 10 mm wide painted lines, seen but never touched. -->
      <geom type="box" material="line" contype="0" conaffinity="0" group="2" mass="0"/>
      <default class="arc">
        <!-- One of the centre circle's 32 arcs: 2 r tan(pi / 32) long. -->
        <geom size="0.0497 0.005 0.001"/>
      </default>
    </default>
  </default>

  <worldbody>
    <light name="key" pos="0 0 6" dir="0 0 -1" directional="true" diffuse="0.6 0.6 0.6"
      castshadow="false"/>
    <light name="fill" pos="-3 -3 4" dir="1 1 -1.2" diffuse="0.3 0.3 0.3" castshadow="false"/>

    <!-- Floor: 6 x 5 m, larger than the field so the walls stand on it. -->
    <geom name="floor" type="plane" size="3 2.5 0.05" material="turf"/>

    <!-- Top-down view of the whole field and walls: at 5.4 m a 45 degree
         vertical field of view spans 4.47 m, the 4.1 m between the walls'
         outer faces plus a margin; at 16:9 the 5.1 m length fits as well. -->
    <camera name="top" pos="0 0 5.4" xyaxes="1 0 0 0 1 0" fovy="45"/>
    <!-- A perspective view from behind the start line, for a livelier video. -->
    <camera name="side" pos="-4.6 0 3.2" xyaxes="0 -1 0 0.55 0 0.835" fovy="50"/>

    <!-- Walls: inner faces on x = +-2.5 m and y = +-2 m; the long walls run
         past the corners so there is no gap. One static body holds them, so a
         contact sensor can match any wall with body2="walls". -->
    <body name="walls">
      <geom name="wall_north" class="wall" pos="0 2.025 0.05" size="2.55 0.025 0.05"/>
      <geom name="wall_south" class="wall" pos="0 -2.025 0.05" size="2.55 0.025 0.05"/>
      <geom name="wall_east" class="wall" pos="2.525 0 0.05" size="0.025 2 0.05"/>
      <geom name="wall_west" class="wall" pos="-2.525 0 0.05" size="0.025 2 0.05"/>
    </body>

    <!-- Markings, 1 mm above the floor: boundary, halfway line, the start and
         target lines at x = -2 m and x = +2 m, and the centre circle (0.5 m
         radius, 32 straight arcs). -->
    <geom name="line_north" class="line" pos="0 1.995 0.001" size="2.5 0.005 0.001"/>
    <geom name="line_south" class="line" pos="0 -1.995 0.001" size="2.5 0.005 0.001"/>
    <geom name="line_east" class="line" pos="2.495 0 0.001" size="0.005 2 0.001"/>
    <geom name="line_west" class="line" pos="-2.495 0 0.001" size="0.005 2 0.001"/>
    <geom name="line_halfway" class="line" pos="0 0 0.001" size="0.005 2 0.001"/>
    <geom name="line_start" class="line" pos="-2 0 0.001" size="0.005 1.5 0.001"
      rgba="0.95 0.95 0.95 0.5"/>
    <geom name="line_target" class="line" pos="2 0 0.001" size="0.005 1.5 0.001"
      rgba="0.95 0.95 0.95 0.5"/>
    <frame name="centre_circle">
      <geom class="arc" pos="0.4976 0.0490 0.001" euler="0 0 1.66888"/>
      <geom class="arc" pos="0.4785 0.1451 0.001" euler="0 0 1.86541"/>
      <geom class="arc" pos="0.4410 0.2357 0.001" euler="0 0 2.06158"/>
      <geom class="arc" pos="0.3865 0.3172 0.001" euler="0 0 2.25811"/>
      <geom class="arc" pos="0.3172 0.3865 0.001" euler="0 0 2.45428"/>
      <geom class="arc" pos="0.2357 0.4410 0.001" euler="0 0 2.65081"/>
      <geom class="arc" pos="0.1451 0.4785 0.001" euler="0 0 2.84698"/>
      <geom class="arc" pos="0.0490 0.4976 0.001" euler="0 0 3.04351"/>
      <geom class="arc" pos="-0.0490 0.4976 0.001" euler="0 0 3.23968"/>
      <geom class="arc" pos="-0.1451 0.4785 0.001" euler="0 0 3.43620"/>
      <geom class="arc" pos="-0.2357 0.4410 0.001" euler="0 0 3.63238"/>
      <geom class="arc" pos="-0.3172 0.3865 0.001" euler="0 0 3.82890"/>
      <geom class="arc" pos="-0.3865 0.3172 0.001" euler="0 0 4.02508"/>
      <geom class="arc" pos="-0.4410 0.2357 0.001" euler="0 0 4.22160"/>
      <geom class="arc" pos="-0.4785 0.1451 0.001" euler="0 0 4.41778"/>
      <geom class="arc" pos="-0.4976 0.0490 0.001" euler="0 0 4.61430"/>
      <geom class="arc" pos="-0.4976 -0.0490 0.001" euler="0 0 4.81048"/>
      <geom class="arc" pos="-0.4785 -0.1451 0.001" euler="0 0 5.00700"/>
      <geom class="arc" pos="-0.4410 -0.2357 0.001" euler="0 0 5.20318"/>
      <geom class="arc" pos="-0.3865 -0.3172 0.001" euler="0 0 5.39970"/>
      <geom class="arc" pos="-0.3172 -0.3865 0.001" euler="0 0 5.59587"/>
      <geom class="arc" pos="-0.2357 -0.4410 0.001" euler="0 0 5.79240"/>
      <geom class="arc" pos="-0.1451 -0.4785 0.001" euler="0 0 5.98857"/>
      <geom class="arc" pos="-0.0490 -0.4976 0.001" euler="0 0 6.18510"/>
      <geom class="arc" pos="0.0490 -0.4976 0.001" euler="0 0 6.38127"/>
      <geom class="arc" pos="0.1451 -0.4785 0.001" euler="0 0 6.57780"/>
      <geom class="arc" pos="0.2357 -0.4410 0.001" euler="0 0 6.77397"/>
      <geom class="arc" pos="0.3172 -0.3865 0.001" euler="0 0 6.97050"/>
      <geom class="arc" pos="0.3865 -0.3172 0.001" euler="0 0 7.16667"/>
      <geom class="arc" pos="0.4410 -0.2357 0.001" euler="0 0 7.36320"/>
      <geom class="arc" pos="0.4785 -0.1451 0.001" euler="0 0 7.55937"/>
      <geom class="arc" pos="0.4976 -0.0490 0.001" euler="0 0 7.75589"/>
    </frame>
  </worldbody>
</mujoco>
