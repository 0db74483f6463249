<!-- Franka Panda for MJX: MuJoCo Menagerie's kinematics and inertias, robosuite's joint damping, gripper and
     torque limits, and primitive collision geoms only (a hand box and one pad box per finger; the arm links do
     not collide: in Lift, Can and Square they never come near the table or the objects).
     envs/panda.py merges a task scene into this file and moves link0 onto the task's mount position. -->
<mujoco model="panda">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.002" integrator="implicitfast" iterations="5" ls_iterations="8"/>

  <default>
    <default class="panda">
      <joint axis="0 0 1" armature="0.1" damping="0.1" range="-2.8973 2.8973"/>
      <geom contype="0" conaffinity="0" group="1" rgba="0.95 0.95 0.95 1"/>
      <default class="wrist">
        <joint damping="0.01"/>
      </default>
      <default class="finger">
        <joint axis="0 1 0" type="slide" range="0 0.04" damping="100" armature="1"/>
        <!-- the finger pads: what touches the objects; torsional friction (condim 4) keeps a handle held off-centre from pivoting -->
        <geom type="box" size="0.009 0.004 0.012" pos="0 0.0055 0.042" contype="1" conaffinity="1" condim="4"
              friction="2 0.05 0.0001" solref="0.004 1" solimp="0.95 0.99 0.001" rgba="0.2 0.2 0.2 1" group="0"/>
      </default>
    </default>
  </default>

  <worldbody>
    <light name="top" pos="0 0 2.5" dir="0 0 -1"/>
    <body name="link0" childclass="panda" pos="-0.56 0 0.912">
      <inertial mass="0.629769" pos="-0.041018 -0.00014 0.049974"
                fullinertia="0.00315 0.00388 0.004285 8.2904e-7 0.00015 8.2299e-6"/>
      <geom type="cylinder" size="0.06 0.05" pos="0 0 0.05"/>
      <body name="link1" pos="0 0 0.333">
        <inertial mass="4.970684" pos="0.003875 0.002081 -0.04762"
                  fullinertia="0.70337 0.70661 0.0091170 -0.00013900 0.0067720 0.019169"/>
        <joint name="joint1"/>
        <geom type="capsule" size="0.06" fromto="0 0 -0.19 0 0 0"/>
        <body name="link2" quat="1 -1 0 0">
          <inertial mass="0.646926" pos="-0.003141 -0.02872 0.003495"
                    fullinertia="0.0079620 2.8110e-2 2.5995e-2 -3.925e-3 1.0254e-2 7.04e-4"/>
          <joint name="joint2" range="-1.7628 1.7628"/>
          <geom type="capsule" size="0.06" fromto="0 0 0 0 -0.2 0"/>
          <body name="link3" pos="0 -0.316 0" quat="1 1 0 0">
            <inertial mass="3.228604" pos="2.7518e-2 3.9252e-2 -6.6502e-2"
                      fullinertia="3.7242e-2 3.6155e-2 1.083e-2 -4.761e-3 -1.1396e-2 -1.2805e-2"/>
            <joint name="joint3"/>
            <geom type="capsule" size="0.055" fromto="0 0 -0.12 0.08 0 0"/>
            <body name="link4" pos="0.0825 0 0" quat="1 1 0 0">
              <inertial mass="3.587895" pos="-5.317e-2 1.04419e-1 2.7454e-2"
                        fullinertia="2.5853e-2 1.9552e-2 2.8323e-2 7.796e-3 -1.332e-3 8.641e-3"/>
              <joint name="joint4" range="-3.0718 -0.0698"/>
              <geom type="capsule" size="0.055" fromto="0 0 0 -0.08 0.1 0"/>
              <body name="link5" pos="-0.0825 0.384 0" quat="1 -1 0 0">
                <inertial mass="1.225946" pos="-1.1953e-2 4.1065e-2 -3.8437e-2"
                          fullinertia="3.5549e-2 2.9474e-2 8.627e-3 -2.117e-3 -4.037e-3 2.29e-4"/>
                <joint name="joint5"/>
                <geom type="capsule" size="0.05" fromto="0 0 -0.25 0 0 0"/>
                <body name="link6" quat="1 1 0 0">
                  <inertial mass="1.666555" pos="6.0149e-2 -1.4117e-2 -1.0517e-2"
                            fullinertia="1.964e-3 4.354e-3 5.433e-3 1.09e-4 -1.158e-3 3.41e-4"/>
                  <joint name="joint6" class="wrist" range="-0.0175 3.7525"/>
                  <geom type="capsule" size="0.05" fromto="0 0 0 0.088 0 0"/>
                  <body name="link7" pos="0.088 0 0" quat="1 1 0 0">
                    <inertial mass="7.35522e-01" pos="1.0517e-2 -4.252e-3 6.1597e-2"
                              fullinertia="1.2516e-2 1.0027e-2 4.815e-3 -4.28e-4 -1.196e-3 -7.41e-4"/>
                    <joint name="joint7" class="wrist"/>
                    <geom type="cylinder" size="0.045 0.04" pos="0 0 0.06"/>
                    <body name="hand" pos="0 0 0.107" quat="0.9238795 0 0 -0.3826834">
                      <inertial mass="0.73" pos="-0.01 0 0.03" diaginertia="0.001 0.0025 0.0017"/>
                      <geom name="hand" type="box" size="0.025 0.1 0.028" pos="0 0 0.03" contype="1" conaffinity="1"/>
                      <!-- the tool centre point between the finger pads: robosuite's grip_site -->
                      <site name="eef" pos="0 0 0.1034" size="0.005" rgba="1 0 0 0.5"/>
                      <body name="left_finger" pos="0 0 0.0584">
                        <inertial mass="0.015" pos="0 0 0" diaginertia="2.375e-6 2.375e-6 7.5e-7"/>
                        <joint name="finger_left" class="finger"/>
                        <geom name="left_pad" class="finger"/>
                      </body>
                      <body name="right_finger" pos="0 0 0.0584" quat="0 0 0 1">
                        <inertial mass="0.015" pos="0 0 0" diaginertia="2.375e-6 2.375e-6 7.5e-7"/>
                        <joint name="finger_right" class="finger"/>
                        <geom name="right_pad" class="finger"/>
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

  <contact>
    <exclude body1="left_finger" body2="right_finger"/>
  </contact>

  <actuator>
    <!-- joint torques from the OSC controller, clipped to robosuite's limits -->
    <motor name="joint1" joint="joint1" ctrlrange="-80 80"/>
    <motor name="joint2" joint="joint2" ctrlrange="-80 80"/>
    <motor name="joint3" joint="joint3" ctrlrange="-80 80"/>
    <motor name="joint4" joint="joint4" ctrlrange="-80 80"/>
    <motor name="joint5" joint="joint5" ctrlrange="-80 80"/>
    <motor name="joint6" joint="joint6" ctrlrange="-12 12"/>
    <motor name="joint7" joint="joint7" ctrlrange="-12 12"/>
    <!-- robosuite's Panda gripper: position servos on the finger openings -->
    <position name="finger_left" joint="finger_left" kp="1000" ctrlrange="0 0.04" forcerange="-20 20"/>
    <position name="finger_right" joint="finger_right" kp="1000" ctrlrange="0 0.04" forcerange="-20 20"/>
  </actuator>
</mujoco>
