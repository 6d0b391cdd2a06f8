<!--
  Franka Emika Panda, 7 torque-controlled joints, primitive collision shapes.

  Kinematics: Franka's published modified-DH parameters (a, d, alpha per joint), written as
  body offsets exactly as in MuJoCo Menagerie's franka_emika_panda/panda.xml, so that the
  controller's own kinematic model (rfl/control) reproduces the simulated flange pose.
  Inertial parameters (masses, centres of mass, inertia tensors): the identified values of
  Gaz et al., "Dynamic Identification of the Franka Emika Panda Robot With Retrieval of
  Feasible Parameters Using Penalty-Based Optimization", RA-L 2019, as listed in MuJoCo
  Menagerie (Apache-2.0).
  Joint friction: 20% of the Coulomb terms (phi_1 = 0.546, 0.872, 0.641, 1.279, 0.839, 0.303,
  0.565 Nm) of the same identification, as `frictionloss`. The Franka closes a torque loop on
  its joint torque sensors below the user's torque interface, which compensates most of the
  motor friction; the 20% that we keep is the residual friction that the user's controller
  sees. With the full values the impedance controller settles 3 mm off its set-point.
  Joint ranges, torque limits (87/87/87/87/12/12/12 Nm): Franka's datasheet.

  Gravity compensation: every moving body has gravcomp="1". MuJoCo applies the gravity
  torque as a passive joint force (qfrc_gravcomp), outside the actuators and their force
  limits, which is what a real Franka does below the user's torque interface: the torque
  the user commands (and the actuators here apply) is the torque on top of gravity.

  Collisions: the arm's capsules have contype=2 conaffinity=0, so they never collide with
  each other or with the peg, only with the fixture and the table (conaffinity bit 2).
-->
<mujoco model="panda">
  <compiler angle="radian" autolimits="true"/>

  <default>
    <default class="panda">
      <joint axis="0 0 1" armature="0.1" damping="0.5" range="-2.8973 2.8973"/>
      <motor ctrllimited="true"/>
      <geom type="capsule" contype="2" conaffinity="0" group="1" rgba="0.92 0.93 0.93 1"
            density="0"/>
      <default class="panda_dark">
        <geom rgba="0.25 0.25 0.25 1"/>
      </default>
    </default>
  </default>

  <worldbody>
    <body name="link0" childclass="panda">
      <inertial mass="0.629769" pos="-0.041018 -0.00014 0.049974"
                fullinertia="0.00315 0.00388 0.004285 8.2904e-7 0.00015 8.2299e-6"/>
      <geom name="link0_base" type="cylinder" size="0.075 0.07" pos="-0.03 0 0.07"
            class="panda_dark"/>
      <body name="link1" pos="0 0 0.333" gravcomp="1">
        <inertial mass="4.970684" pos="0.003875 0.002081 -0.04762"
                  fullinertia="0.70337 0.70661 0.0091170 -0.00013900 0.0067720 0.019169"/>
        <joint name="joint1" frictionloss="0.109"/>
        <geom name="link1_body" fromto="0 0 -0.19 0 0 -0.02" size="0.06"/>
        <body name="link2" quat="1 -1 0 0" gravcomp="1">
          <inertial mass="0.646926" pos="-0.003141 -0.02872 0.003495"
                    fullinertia="0.0079620 2.8110e-2 2.5995e-2 -3.925e-3 1.0254e-2 7.04e-4"/>
          <joint name="joint2" range="-1.7628 1.7628" frictionloss="0.174"/>
          <geom name="link2_body" fromto="0 0 0 0 -0.19 0" size="0.06"/>
          <body name="link3" pos="0 -0.316 0" quat="1 1 0 0" gravcomp="1">
            <inertial mass="3.228604" pos="2.7518e-2 3.9252e-2 -6.6502e-2"
                      fullinertia="3.7242e-2 3.6155e-2 1.083e-2 -4.761e-3 -1.1396e-2 -1.2805e-2"/>
            <joint name="joint3" frictionloss="0.128"/>
            <geom name="link3_body" fromto="0 0 -0.12 0 0 -0.02" size="0.06"/>
            <geom name="link3_elbow" fromto="0.0825 0 -0.03 0.0825 0 0.0" size="0.055"/>
            <body name="link4" pos="0.0825 0 0" quat="1 1 0 0" gravcomp="1">
              <inertial mass="3.587895" pos="-5.317e-2 1.04419e-1 2.7454e-2"
                        fullinertia="2.5853e-2 1.9552e-2 2.8323e-2 7.796e-3 -1.332e-3 8.641e-3"/>
              <joint name="joint4" range="-3.0718 -0.0698" frictionloss="0.256"/>
              <geom name="link4_body" fromto="-0.0825 0.05 0 -0.0825 0.16 0" size="0.055"/>
              <body name="link5" pos="-0.0825 0.384 0" quat="1 -1 0 0" gravcomp="1">
                <inertial mass="1.225946" pos="-1.1953e-2 4.1065e-2 -3.8437e-2"
                          fullinertia="3.5549e-2 2.9474e-2 8.627e-3 -2.117e-3 -4.037e-3 2.29e-4"/>
                <joint name="joint5" frictionloss="0.168"/>
                <geom name="link5_forearm" fromto="0 0.07 -0.22 0 0.07 -0.12" size="0.045"/>
                <geom name="link5_wrist" fromto="0 0 -0.1 0 0 -0.03" size="0.055"/>
                <body name="link6" quat="1 1 0 0" gravcomp="1">
                  <inertial mass="1.666555" pos="6.0149e-2 -1.4117e-2 -1.0517e-2"
                            fullinertia="1.964e-3 4.354e-3 5.433e-3 1.09e-4 -1.158e-3 3.41e-4"/>
                  <joint name="joint6" range="-0.0175 3.7525" frictionloss="0.061"/>
                  <geom name="link6_body" fromto="0.0 0 -0.01 0.06 0 -0.01" size="0.05"/>
                  <body name="link7" pos="0.088 0 0" quat="1 1 0 0" gravcomp="1">
                    <inertial mass="7.35522e-01" pos="1.0517e-2 -4.252e-3 6.1597e-2"
                              fullinertia="1.2516e-2 1.0027e-2 4.815e-3 -4.28e-4 -1.196e-3 -7.41e-4"/>
                    <joint name="joint7" frictionloss="0.113"/>
                    <geom name="link7_body" type="cylinder" fromto="0 0 -0.03 0 0 0.097"
                          size="0.045" class="panda_dark"/>
                    <!-- The flange: Franka's EE mounting face, 0.107 m along link 7's z. -->
                    <body name="flange" pos="0 0 0.107" gravcomp="1">
                      <geom name="flange_plate" type="cylinder" size="0.0315 0.005"
                            pos="0 0 -0.005" class="panda_dark"/>
                      <site name="flange" size="0.005" rgba="1 0 0 0" group="4"/>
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

  <actuator>
    <motor class="panda" name="actuator1" joint="joint1" ctrlrange="-87 87"/>
    <motor class="panda" name="actuator2" joint="joint2" ctrlrange="-87 87"/>
    <motor class="panda" name="actuator3" joint="joint3" ctrlrange="-87 87"/>
    <motor class="panda" name="actuator4" joint="joint4" ctrlrange="-87 87"/>
    <motor class="panda" name="actuator5" joint="joint5" ctrlrange="-12 12"/>
    <motor class="panda" name="actuator6" joint="joint6" ctrlrange="-12 12"/>
    <motor class="panda" name="actuator7" joint="joint7" ctrlrange="-12 12"/>
  </actuator>

  <sensor>
    <actuatorfrc name="tau1" actuator="actuator1"/>
    <actuatorfrc name="tau2" actuator="actuator2"/>
    <actuatorfrc name="tau3" actuator="actuator3"/>
    <actuatorfrc name="tau4" actuator="actuator4"/>
    <actuatorfrc name="tau5" actuator="actuator5"/>
    <actuatorfrc name="tau6" actuator="actuator6"/>
    <actuatorfrc name="tau7" actuator="actuator7"/>
  </sensor>
</mujoco>
