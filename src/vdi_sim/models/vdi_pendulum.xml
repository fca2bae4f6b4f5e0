<!--
  The default VDI plant in 3-D (vdi-model.md sections 4 and 9): a rigid body on a universal joint
  at the base point O, on a base that translates in world x, y, z.

  Chain: world - vdi_base (slides base_x, base_y, base_z) - vdi_gimbal (hinge pitch about the
  base's y) - vdi_body (hinge roll about x_b). The body's orientation is R = Ry(pitch) Rx(roll):
  the joint angles are the REP-103 roll and pitch of vdi_body (fixed axes X-Y-Z, yaw 0).

  Body: m = 85 kg, centre of mass at r_C = 1.25 m along z_b, I_C = m L^2 / 12 = 22.95 kg m^2
  (L = 1.8 m) about x_b and y_b, 0.10625 kg m^2 about z_b (a solid rod of radius 0.05 m,
  m rho^2 / 2); K_d = 2 N m s/rad on both hinges. The gimbal is a point of negligible mass at O.

  Sensors on vdi_body, P at l = 2 m along z_b: vdi_front at P + d/2 x_b, vdi_rear at P - d/2 x_b
  (d = 0.25 m), vdi_left at P + w y_b (w = 0.25 m), vdi_gyro at P. MuJoCo's accelerometer reads
  the specific force (+g up at rest) in the site frame, its gyro the body rate.

  A replacement model keeps the site names, the three slide joints of the base, two hinges with
  a motor each between the base and the body carrying the sites, and the sensors on those sites.
-->
<mujoco model="vdi_pendulum">
  <compiler angle="radian" autolimits="true"/>
  <option gravity="0 0 -9.81"/>
  <default>
    <geom contype="0" conaffinity="0"/>
  </default>
  <worldbody>
    <body name="vdi_base">
      <joint name="base_x" type="slide" axis="1 0 0"/>
      <joint name="base_y" type="slide" axis="0 1 0"/>
      <joint name="base_z" type="slide" axis="0 0 1"/>
      <inertial pos="0 0 0" mass="10" diaginertia="0.1 0.1 0.1"/>
      <geom type="box" size="0.3 0.3 0.05" pos="0 0 -0.05" rgba="0.5 0.5 0.5 1"/>
      <body name="vdi_gimbal">
        <joint name="pitch" type="hinge" axis="0 1 0" damping="2"/>
        <inertial pos="0 0 0" mass="1e-6" diaginertia="1e-9 1e-9 1e-9"/>
        <body name="vdi_body">
          <joint name="roll" type="hinge" axis="1 0 0" damping="2"/>
          <inertial pos="0 0 1.25" mass="85" diaginertia="22.95 22.95 0.10625"/>
          <geom type="cylinder" fromto="0 0 0 0 0 1.8" size="0.05" rgba="0.2 0.4 0.8 1"/>
          <site name="vdi_front" pos="0.125 0 2"/>
          <site name="vdi_rear" pos="-0.125 0 2"/>
          <site name="vdi_left" pos="0 0.25 2"/>
          <site name="vdi_gyro" pos="0 0 2"/>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="roll_motor" joint="roll"/>
    <motor name="pitch_motor" joint="pitch"/>
  </actuator>
  <sensor>
    <accelerometer name="front" site="vdi_front"/>
    <accelerometer name="rear" site="vdi_rear"/>
    <accelerometer name="left" site="vdi_left"/>
    <gyro name="gyro" site="vdi_gyro"/>
  </sensor>
</mujoco>
