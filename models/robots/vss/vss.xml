<!--
  An IEEE Very Small Size Soccer (VSSS) robot: a two-wheeled robot that fits
  in a 7.5 cm cube (the league's size rule), 0.2 kg, 0.025 m wheels on a
  0.065 m track.

  Published figures it is built from (units as published):
  - IEEE VSSS rules: every robot fits in a 7.5 cm x 7.5 cm x 7.5 cm cube,
    wheels included.
  - ThundeRatz, TraveSim "Generic VSS Robot" (github.com/ThundeRatz/travesim,
    urdf/README.md and urdf/generic_vss_robot.urdf): wheel radius 25 mm,
    wheel thickness 8 mm, wheel mass 18 g, a 75 x 79 x 2 mm top plate of
    12 g, total mass about 180 g.
  - RoboCIn, rSim (github.com/robocin/rSim, src/vssconfig.h): wheel radius
    0.026 m, 0.12 kg body, 0.015 kg wheels, wheel motor 0.0725 N m at most,
    440 rpm at most; four 0.001 kg caster balls.

  Choices of ours: the track, 0.065 m, is the widest that keeps the 8 mm
  wheels 1 mm inside the cube (0.075 - 0.008 - 2 x 0.001); the mass, 0.2 kg,
  is the published robots' 0.15-0.18 kg plus a battery's worth of margin.

  Frame: the body "vss" has its origin on the wheel axle, midway between the
  wheels, 0.025 m (the wheel radius) above the floor; +x is forward, +z up,
  the left wheel is at +y and both wheel axes point along +y, so a positive
  wheel torque drives the robot forward.

  Units: metres, kilograms, seconds, radians, newtons, newton-metres.
-->
<mujoco model="ovruf_vss">
  <compiler angle="radian" autolimits="true"/>

  <option timestep="0.002" integrator="implicitfast" cone="elliptic"/>

  <default>
    <default class="vss">
      <default class="wheel">
        <!-- Wheel torque: the trials command torque (a current-controlled
             driver), capped at 0.005 N m, far below rSim's 0.0725 N m
             motor: 2 x 0.005 / 0.025 = 0.4 N, 2.0 m/s^2 at rest, 0.9 m/s^2
             left at 0.7 m/s. The cap is for the trials' speed loop, a PI
             that overshoots its setpoint when it has torque to spare: at
             0.016 N m this robot reached 0.85 m/s in protocol trials, at
             0.005 N m 0.72 m/s (100 seeds, six methods). Braking cannot tip
             it: its centre of mass is over the axle and 0.037 m up, the
             front skid 0.033 m ahead, so it would tip above 9.81 x 0.033 /
             0.037 = 8.7 m/s^2, and a full brake at 0.7 m/s, the torque plus
             the damping below, is 3.1 m/s^2. Viscous loss of the gearbox
             0.0001 N m s/rad (an estimate): the top speed against it is
             0.005 x 0.025 / 0.0001 = 1.25 m/s. Reflected rotor inertia
             2e-6 kg m^2, an estimate for a micro gear motor. -->
        <joint type="hinge" axis="0 1 0" damping="0.0001" armature="2e-6"
          actuatorfrcrange="-0.005 0.005"/>
        <!-- Nylon wheel with a rubber ring: 0.025 m radius, 0.008 m wide,
             0.018 kg. It touches the floor through the ellipsoid of class
             "tread" (see models/robot.xml for why); this cylinder carries
             the mass and the look and does not collide. -->
        <geom type="cylinder" size="0.025 0.004" euler="1.5707963 0 0" mass="0.018"
          contype="0" conaffinity="0" group="2" rgba="0.1 0.1 0.1 1"/>
      </default>
      <default class="tread">
        <!-- The tyre's contact: one point under the axle, friction 1.
             Massless: the cylinder above has the inertia. -->
        <geom type="ellipsoid" size="0.025 0.004 0.025" mass="0"
          friction="1 0.005 0.0001" group="3" rgba="0.1 0.1 0.1 1"/>
      </default>
      <default class="skid">
        <!-- Skid ball: 0.004 m radius, 0.001 kg (rSim's caster balls weigh
             0.001 kg), frictionless (condim 1) and winning the contact
             parameters against the floor (priority 1). -->
        <geom type="sphere" size="0.004" mass="0.001" condim="1" priority="1"
          rgba="0.7 0.7 0.7 1"/>
      </default>
      <default class="visual">
        <geom contype="0" conaffinity="0" group="2" mass="0"/>
      </default>
    </default>
  </default>

  <worldbody>
    <body name="vss" pos="0 0 0.025" childclass="vss">
      <freejoint name="root"/>
      <!-- Chassis between the wheels: 0.075 m long, 0.048 m wide, from
           0.005 m to 0.071 m above the floor; 0.15 kg (motors, board,
           battery). -->
      <geom name="chassis" type="box" size="0.0375 0.024 0.033" pos="0 0 0.013" mass="0.15"
        rgba="0.95 0.95 0.95 1"/>
      <!-- Top plate with the team's colour tag, over the wheels: the full
           0.075 m x 0.075 m of the cube, 0.004 m thick, at 0.071-0.075 m
           above the floor; 0.012 kg. -->
      <geom name="lid" type="box" size="0.0375 0.0375 0.002" pos="0 0 0.048" mass="0.012"
        rgba="0.95 0.8 0.1 1"/>
      <!-- Skid balls 0.033 m ahead of and behind the axle, touching the
           floor: they keep the robot level where VSSS robots rock on their
           chassis edges. -->
      <geom name="skid_front" class="skid" pos="0.033 0 -0.021"/>
      <geom name="skid_rear" class="skid" pos="-0.033 0 -0.021"/>
      <!-- Heading marker on the lid. -->
      <geom name="nose" class="visual" type="box" size="0.015 0.005 0.001" pos="0.018 0 0.0505"
        rgba="0.1 0.35 0.8 1"/>
      <site name="imu" pos="0 0 0" size="0.005"/>
      <!-- Wheels 0.0325 m either side of the centre: track 0.065 m. -->
      <body name="left_wheel" pos="0 0.0325 0">
        <joint name="left_wheel" class="wheel"/>
        <geom name="left_tyre" class="wheel"/>
        <geom name="left_tread" class="tread"/>
      </body>
      <body name="right_wheel" pos="0 -0.0325 0">
        <joint name="right_wheel" class="wheel"/>
        <geom name="right_tyre" class="wheel"/>
        <geom name="right_tread" class="tread"/>
      </body>
    </body>
  </worldbody>

  <!-- ovruf/robot.py drops these and adds its own, with the same names; they
       are here so that the file also runs on its own. -->
  <actuator>
    <motor name="left" joint="left_wheel" ctrlrange="-0.005 0.005"/>
    <motor name="right" joint="right_wheel" ctrlrange="-0.005 0.005"/>
  </actuator>
</mujoco>
