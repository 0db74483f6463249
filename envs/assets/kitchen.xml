<!-- Derived by envs/assets/derive_kitchen.py from gymnasium-robotics 1.4.2's kitchen_franka model
     (Copyright 2020 Google LLC and the Farama Foundation; the Franka model after Vikash Kumar's), licensed under
     the Apache License, Version 2.0: https://www.apache.org/licenses/LICENSE-2.0. Changed: collision geometry,
     explicit inertias, no visuals (see the script's docstring). -->
<mujoco model="franka_kitchen">
  <compiler angle="radian" meshdir="../franka_assets/meshes" texturedir="textures" inertiagrouprange="3 5"/>

  <size nkey="1" nuser_geom="1" nuser_actuator="5"/>

  <visual>
    <global offwidth="2560" offheight="1920"/>
    <quality offsamples="8"/>
    <map force="0.1" fogend="5"/>
  </visual>

  <default>
    <default class="panda">
      <joint limited="true"/>
      <general ctrllimited="true" forcelimited="true" input="pos" biastype="affine" biasprm="0 -1" user="1002 40 2001 -0.005 0.005"/>
      <default class="panda_viz">
        <geom type="mesh" contype="0" conaffinity="0" rgba="0.95 0.99 0.92 1"/>
        <general user="1002 40 2001 -0.005 0.005"/>
      </default>
      <default class="panda_col">
        <geom type="mesh" group="3" rgba="0.5 0.6 0.7 1"/>
        <general user="1002 40 2001 -0.005 0.005"/>
      </default>
      <default class="panda_arm">
        <joint damping="100"/>
        <general user="1002 40 2001 -0.005 0.005"/>
      </default>
      <default class="panda_forearm">
        <joint damping="10"/>
        <general user="1002 40 2001 -0.005 0.005"/>
      </default>
      <default class="panda_finger">
        <joint armature="5" damping="100"/>
        <geom conaffinity="0" condim="6" group="3" friction="1 0.5" solref="0.01" solimp="0.8 0.9" margin="0.001" rgba="0.5 0.6 0.7 0.4"/>
        <general user="1002 40 2001 -0.0001 0.0001"/>
      </default>
    </default>
    <default class="panda_overlay">
      <joint armature="1" damping="1000" frictionloss="10" limited="false"/>
      <geom type="mesh" contype="0" conaffinity="0" group="2" rgba="0.42 0.42 0.42 0.5"/>
    </default>
    <default class="oven">
      <joint armature="0.001" damping="2" limited="true"/>
      <geom type="mesh" contype="0" conaffinity="0" group="1"/>
      <default class="ovenlight">
        <light attenuation="0.03 0.03 0.03" cutoff="100" exponent="25" diffuse="0.7 0.65 0.65"/>
      </default>
      <default class="oven_collision">
        <geom conaffinity="1" group="4" margin="0.001"/>
      </default>
    </default>
    <default class="counters">
      <joint armature="0.01" damping="2" frictionloss="2" limited="true"/>
      <geom type="mesh" contype="0" conaffinity="0" group="1"/>
      <default class="counter_collision">
        <geom conaffinity="1" group="4" margin="0.001"/>
      </default>
    </default>
    <default class="backwall">
      <geom contype="0" conaffinity="0" group="1"/>
      <default class="wall_collision">
        <geom conaffinity="1" group="4" margin="0.001"/>
      </default>
    </default>
    <default class="slidecabinet">
      <joint armature="0.01" damping="2" frictionloss="2" limited="true"/>
      <geom type="mesh" contype="0" conaffinity="0" group="1"/>
      <default class="slide_collision">
        <geom conaffinity="1" group="4" margin="0.001"/>
      </default>
    </default>
    <default class="hingecabinet">
      <joint armature="0.01" damping="2" frictionloss="2" limited="true"/>
      <geom type="mesh" contype="0" conaffinity="0" group="1"/>
      <default class="hinge_collision">
        <geom conaffinity="1" group="4" solimp="0.8 0.9 0.01" margin="0.001"/>
      </default>
    </default>
    <default class="microwave">
      <joint armature="0.01" damping="2" frictionloss="2" limited="true"/>
      <geom type="mesh" contype="0" conaffinity="0" group="1"/>
      <default class="micro_collision">
        <geom conaffinity="1" group="4" solimp="0.8 0.9 0.01" margin="0.001"/>
      </default>
    </default>
    <default class="kettle">
      <joint armature="0.01" damping="2" frictionloss="2" limited="true"/>
      <geom type="mesh" contype="0" conaffinity="0" group="1"/>
      <default class="kettle_collision">
        <geom contype="1" conaffinity="1" condim="4" group="4" solimp="0.8 0.9 0.01" margin="0.001"/>
      </default>
    </default>
  </default>

  <worldbody>
    <site name="xaxis" size="0.005 0.5" pos="0.5 0 0" quat="0.707388 0 0.706825 0" type="capsule" group="3" rgba="1 0 0 0.25"/>
    <site name="yaxis" size="0.005 0.5" pos="0 0.5 0" quat="0.707388 0.706825 0 0" type="capsule" group="3" rgba="0 1 0 0.25"/>
    <camera name="left_cap" quat="0.780273 0.490172 -0.220077 -0.320112" pos="-1.2 -0.5 1.8"/>
    <camera name="right_cap" quat="0.762214 0.501456 0.210612 0.351019" pos="1.2 -0.5 1.8"/>
    <body pos="0 0 1.8" quat="0.707388 0 0 0.706825">
      <inertial pos="0 0 1.8" quat="0.707388 0 0 0.706825" mass="0" diaginertia="0 0 0"/>
      <body name="panda0_link0" childclass="panda">
        <inertial pos="-0.0291898 -0.000879466 0.0566032" quat="0.00411744 0.564916 0.0132875 0.825031" mass="2.91242" diaginertia="0.0122527 0.011364 0.00827785"/>
        <body name="panda0_link1" pos="0 0 0.333">
          <inertial pos="1.13988e-05 -0.0312655 -0.0693733" quat="0.98466 0.174481 -0.000101814 0.000347661" mass="2.7063" diaginertia="0.0160285 0.0150276 0.00533183"/>
          <joint name="robot:panda0_joint1" class="panda_arm" range="-2.8973 2.8973"/>
          <body name="panda0_link2" quat="0.707107 -0.707107 0 0">
            <inertial pos="-1.31766e-05 -0.0703216 0.0311782" quat="0.57484 0.818266 -6.05941e-05 -6.61511e-05" mass="2.73046" diaginertia="0.0163724 0.0153528 0.0053937"/>
            <joint name="robot:panda0_joint2" class="panda_arm" range="-1.7628 1.7628"/>
            <body name="panda0_link3" pos="0 -0.316 0" quat="0.707107 0.707107 0 0">
              <inertial pos="0.0443483 0.0249283 -0.03813" quat="0.0615264 0.349824 0.234291 0.904956" mass="2.04104" diaginertia="0.0087048 0.00852619 0.00365919"/>
              <joint name="robot:panda0_joint3" class="panda_arm" range="-2.8973 2.8973"/>
              <body name="panda0_link4" pos="0.0825 0 0" quat="0.707107 0.707107 0 0">
                <inertial pos="-0.0385503 0.0395256 0.0247162" quat="0.813566 0.465041 0.309792 0.160858" mass="2.08129" diaginertia="0.00900688 0.00883179 0.00377335"/>
                <joint name="robot:panda0_joint4" class="panda_arm" range="-3.0718 -0.4"/>
                <body name="panda0_link5" pos="-0.0825 0.384 0" quat="0.707107 -0.707107 0 0">
                  <inertial pos="-6.36778e-05 0.0384124 -0.10997" quat="0.990767 -0.135571 0.000963106 0.000694401" mass="3.00049" diaginertia="0.0261858 0.0252422 0.00534818"/>
                  <joint name="robot:panda0_joint5" class="panda_forearm" range="-2.8973 2.8973"/>
                  <body name="panda0_link6" quat="0.500398 0.5 -0.499602 0.5">
                    <inertial pos="0.0510023 0.00693267 0.00616899" quat="-0.0460841 0.754362 0.0444941 0.653325" mass="1.3235" diaginertia="0.00401813 0.00328514 0.00207945"/>
                    <joint name="robot:panda0_joint6" class="panda_forearm" range="-1.6573 2.1127"/>
                    <body name="panda0_link7" pos="0.088 0 0" quat="0.653541 0.653021 -0.270491 0.270706">
                      <inertial pos="0.00168209 0.00168489 0.120759" quat="0.265413 0.275796 0.665876 0.640392" mass="1.01909" diaginertia="0.00350182 0.00286042 0.00112231"/>
                      <joint name="robot:panda0_joint7" class="panda_forearm" range="-2.8973 2.8973"/>
                      <geom size="0.0293686 0.0438782 0.0709074" pos="0.0122682 0.012302 0.0799662" quat="0.63547 0.278021 -0.670462 0.263369" type="box" conaffinity="0" group="3"/>
                      <geom size="0.0316249 0.0465295 0.102917" pos="-0.00113696 -0.00111078 0.128761" quat="0.64485 0.661545 -0.274283 -0.267013" type="box" conaffinity="0" group="3"/>
                      <site name="end_effector" size="0.01" pos="0 0 0.21" quat="0.92388 0 0 -0.382683"/>
                      <body name="panda0_leftfinger" childclass="panda_finger" pos="0 0 0.1654" quat="0.92388 0 0 -0.382683">
                        <inertial pos="-1.57863e-05 0.0118731 0.0434103" quat="0.705868 0.0310348 -0.0314925 0.706962" mass="0.0927059" diaginertia="6.57134e-05 6.09611e-05 1.09932e-05"/>
                        <joint name="robot:panda0_finger_joint1" type="slide" range="0 0.04" axis="0 1 0"/>
                        <geom size="0.0185 0.012 0.0175" pos="0 0.014 0.015" quat="0.999888 0.0149994 0 0" type="box" margin="0"/>
                        <geom size="0.0219314 0.0161958 0.0366071" pos="0 0.0130991 0.0589484" type="box"/>
                      </body>
                      <body name="panda0_rightfinger" childclass="panda_finger" pos="0 0 0.1654" quat="0.92388 0 0 -0.382683">
                        <inertial pos="1.57863e-05 -0.0118731 0.0434103" quat="0.705868 -0.0310348 0.0314925 0.706962" mass="0.0927059" diaginertia="6.57134e-05 6.09611e-05 1.09932e-05"/>
                        <joint name="robot:panda0_finger_joint2" type="slide" range="0 0.04" axis="0 -1 0"/>
                        <geom size="0.0185 0.012 0.0175" pos="0 -0.014 0.015" quat="0.999888 -0.0149994 0 0" type="box" margin="0"/>
                        <geom size="0.0219314 0.0161958 0.0366071" pos="0 -0.0130991 0.0589484" type="box"/>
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
    <body name="desk" pos="-0.1 0.75 0">
      <inertial pos="-0.1 0.75 0" mass="0" diaginertia="0 0 0"/>
      <body name="counters1">
        <inertial pos="0 0 0" mass="0" diaginertia="0 0 0"/>
        <body name="counters" childclass="counters">
          <inertial pos="-0.0148615 -0.300057 0.937989" quat="0.0573834 0.612732 0.250384 0.747378" mass="10.54" diaginertia="12.2849 12.03 5.32057"/>
        </body>
      </body>
      <body name="oven">
        <inertial pos="0 0 0" mass="0" diaginertia="0 0 0"/>
        <body name="ovenroot" childclass="oven" pos="0.115 -0.2921 0.9834">
          <inertial pos="-0.0166774 0.154194 -0.182548" quat="0.999165 -0.0408552 -4.22387e-05 0.000873663" mass="6.2" diaginertia="2.41836 1.81895 1.51746"/>
          <geom class="oven_collision" size="0.5 0.625 0.81" pos="-0.017 0.28 -0.175" type="box" conaffinity="2" margin="0" mass="5"/>
          <body name="knob 1" pos="-0.148 0.22 1.243" quat="0.707388 0.706825 0 0">
            <inertial pos="0 0 0.0255" quat="0.5 0.5 -0.5 0.5" mass="0.02" diaginertia="2.08333e-05 1.83483e-05 1.13217e-05"/>
            <joint name="knob_Joint_1" range="-1.57 0"/>
            <geom class="oven_collision" size="0.014 0.048 0.018" pos="0 0 0.038" type="box" margin="0" mass="0.01"/>
            <geom class="oven_collision" size="0.05 0.008" pos="0 0 0.013" type="capsule" margin="0" mass="0.01"/>
            <site name="knob1_site" size="0.01" pos="0 0 0.038" group="3" rgba="1 1 0 1"/>
          </body>
          <body name="Burner 1" pos="0.206 -0.119 0.61">
            <inertial pos="0 0 0" mass="0.01" diaginertia="0.001 0.001 0.001"/>
            <joint name="bottom_right_burner" type="slide" range="-0.009 0" axis="0 0 -1"/>
          </body>
          <body name="knob 2" pos="-0.271 0.22 1.243" quat="0.707388 0.706825 0 0">
            <inertial pos="0 0 0.0255" quat="0.5 0.5 -0.5 0.5" mass="0.02" diaginertia="2.08333e-05 1.83483e-05 1.13217e-05"/>
            <joint name="knob_Joint_2" range="-1.57 0"/>
            <geom class="oven_collision" size="0.014 0.048 0.018" pos="0 0 0.038" type="box" margin="0" mass="0.01"/>
            <geom class="oven_collision" size="0.05 0.008" pos="0 0 0.013" type="capsule" margin="0" mass="0.01"/>
            <site name="knob2_site" size="0.01" pos="0 0 0.038" group="3" rgba="0 0 1 1"/>
          </body>
          <body name="Burner 2" pos="-0.24 -0.119 0.61">
            <inertial pos="0 0 0" mass="0.01" diaginertia="0.001 0.001 0.001"/>
            <joint name="bottom_left_burner" type="slide" stiffness="1" range="-0.009 0" axis="0 0 -1"/>
          </body>
          <body name="knob 3" pos="-0.148 0.22 1.357" quat="0.707388 0.706825 0 0">
            <inertial pos="0 0 0.0255" quat="0.5 0.5 -0.5 0.5" mass="0.02" diaginertia="2.08333e-05 1.83483e-05 1.13217e-05"/>
            <joint name="knob_Joint_3" range="-1.57 0"/>
            <geom class="oven_collision" size="0.014 0.048 0.018" pos="0 0 0.038" type="box" margin="0" mass="0.01"/>
            <geom class="oven_collision" size="0.05 0.008" pos="0 0 0.013" type="capsule" margin="0" mass="0.01"/>
            <site name="knob3_site" size="0.01" pos="0 0 0.038" group="3" rgba="0 1 0 1"/>
          </body>
          <body name="Burner 3" pos="0.204 0.322 0.61">
            <inertial pos="0 0 0" mass="0.01" diaginertia="0.001 0.001 0.001"/>
            <joint name="top_right_burner" type="slide" stiffness="1" range="-0.009 0" axis="0 0 -1"/>
          </body>
          <body name="knob 4" pos="-0.271 0.22 1.357" quat="0.707388 0.706825 0 0">
            <inertial pos="0 0 0.0255" quat="0.5 0.5 -0.5 0.5" mass="0.02" diaginertia="2.08333e-05 1.83483e-05 1.13217e-05"/>
            <joint name="knob_Joint_4" range="-1.57 0"/>
            <geom class="oven_collision" size="0.014 0.048 0.018" pos="0 0 0.038" type="box" margin="0" mass="0.01"/>
            <geom class="oven_collision" size="0.05 0.008" pos="0 0 0.013" type="capsule" margin="0" mass="0.01"/>
            <site name="knob4_site" size="0.01" pos="0 0 0.038" group="3" rgba="1 0 0 1"/>
          </body>
          <body name="Burner 4" pos="-0.237 0.322 0.61">
            <inertial pos="0 0 0" mass="0.01" diaginertia="0.001 0.001 0.001"/>
            <joint name="top_left_burner" type="slide" stiffness="1" range="-0.009 0" axis="0 0 -1"/>
          </body>
        </body>
        <body name="hoodroot" childclass="oven" pos="0.1 0.188 2.33">
          <inertial pos="0 0.073 -0.046" mass="2" diaginertia="0.084864 0.177603 0.243267"/>
          <body name="lightswitchbaseroot" pos="-0.4 -0.2473 -0.05">
            <inertial pos="-0.4 -0.2473 -0.05" mass="0" diaginertia="0 0 0"/>
            <body name="lightswitchroot">
              <inertial pos="-0.0046 0.35 0.0131" mass="0.1" diaginertia="0.001 0.001 0.001"/>
              <joint name="light_switch" range="-0.7 0" frictionloss="1"/>
              <geom class="oven_collision" size="0.021 0.03" pos="0.0263 -0.065 0" quat="0.693288 -0.692736 -0.140536 0.140424" type="capsule" margin="0" mass="0"/>
              <site name="light_site" size="0.01" pos="0.0315 -0.075 0" group="3" rgba="1 0 0 1"/>
            </body>
          </body>
          <body name="lightblock_hinge" pos="-0.0044 -0.3 -0.1361">
            <inertial pos="-0.0046 0.35 0.0131" mass="0.01" diaginertia="0.001 0.001 0.001"/>
            <joint name="light_joint" type="slide" range="-0.05 0" frictionloss="1" axis="0 0 -1"/>
          </body>
        </body>
      </body>
      <body name="backwall">
        <inertial pos="0 0 0" mass="0" diaginertia="0 0 0"/>
        <body name="wallroot" childclass="backwall" pos="0.059 0.584 1.587">
          <inertial pos="-0.11 0.06 0.3725" quat="0.5 0.5 0.5 0.5" mass="0.4" diaginertia="0.257784 0.212433 0.0468575"/>
        </body>
        <body name="wall2" childclass="backwall" pos="-1.305 -0.546 1.587" quat="0.707388 0 0 0.706825">
          <inertial pos="0.044 0.06 0.3725" quat="0.5 0.5 0.5 0.5" mass="0.4" diaginertia="0.201336 0.155985 0.0468575"/>
        </body>
      </body>
      <body name="slidecabinet" pos="0.4 0.3 2.6">
        <inertial pos="0.4 0.3 2.6" mass="0" diaginertia="0 0 0"/>
        <body name="slide" childclass="slidecabinet">
          <inertial pos="0.00488889 0.0306667 0" quat="0.0489912 0.705408 -0.0489912 0.705408" mass="1.8" diaginertia="0.202614 0.172372 0.0897622"/>
          <body name="slidelink" pos="-0.225 -0.32 0">
            <inertial pos="-0.0753529 -0.055 0" quat="0.440979 0.440984 0.552751 0.552753" mass="0.34" diaginertia="0.0103416 0.00696658 0.00442725"/>
            <joint name="slide_cabinet" type="slide" range="0 0.44" axis="1 0 0"/>
            <geom class="slide_collision" size="0.225 0.03 0.195" pos="0 -0.02 0" type="box" margin="0" mass="0.2"/>
            <geom class="slide_collision" size="0.019 0.053" pos="-0.183 -0.06 -0.114" quat="0.707388 0.706825 0 0" type="capsule" margin="0" mass="0.02"/>
            <geom class="slide_collision" size="0.019 0.053" pos="-0.183 -0.06 0.114" quat="0.707388 0.706825 0 0" type="capsule" margin="0" mass="0.02"/>
            <geom class="slide_collision" size="0.022 0.159" pos="-0.183 -0.123 0" type="capsule" margin="0" mass="0.1"/>
            <site name="slide_site" size="0.01" pos="-0.183 -0.123 0" group="3"/>
          </body>
        </body>
      </body>
      <body name="hingecabinet" pos="-0.504 0.28 2.6">
        <inertial pos="-0.504 0.28 2.6" mass="0" diaginertia="0 0 0"/>
        <body name="hingecab" childclass="hingecabinet">
          <inertial pos="0 0.0589474 0" quat="0 0.707107 0 0.707107" mass="1.9" diaginertia="0.186025 0.154987 0.108585"/>
          <body name="hingeleftdoor" pos="-0.38 -0.32 0">
            <inertial pos="0.232588 -0.0536471 0" quat="0.804421 2.95203e-05 1.70369e-05 0.59406" mass="0.34" diaginertia="0.00796985 0.00472598 0.00460893"/>
            <joint name="left_hinge_cabinet" range="-1.57 0"/>
            <geom class="hinge_collision" size="0.193 0.03 0.2" pos="0.184 -0.015 0" type="box" margin="0" mass="0.2"/>
            <geom class="hinge_collision" size="0.022 0.16" pos="0.302 -0.128 0" type="capsule" margin="0" mass="0.1"/>
            <geom class="hinge_collision" size="0.019 0.053" pos="0.302 -0.061 0.114" quat="0.707388 0.706825 0 0" type="capsule" margin="0" mass="0.02"/>
            <geom class="hinge_collision" size="0.019 0.053" pos="0.302 -0.061 -0.114" quat="0.707388 0.706825 0 0" type="capsule" margin="0" mass="0.02"/>
            <site name="hinge_site1" size="0.01" pos="0.302 -0.128 0" group="3" rgba="1 0 0 1"/>
          </body>
          <body name="hingerightdoor" pos="0.38 -0.32 0">
            <inertial pos="-0.233176 -0.0536471 0" quat="0.594179 -1.38355e-05 -2.51838e-05 0.804333" mass="0.34" diaginertia="0.00794783 0.00472865 0.00458958"/>
            <joint name="right_hinge_cabinet" range="0 1.57"/>
            <geom class="hinge_collision" size="0.022 0.16" pos="-0.302 -0.128 0" type="capsule" margin="0" mass="0.1"/>
            <geom class="hinge_collision" size="0.019 0.053" pos="-0.302 -0.061 -0.114" quat="0.707388 0.706825 0 0" type="capsule" margin="0" mass="0.02"/>
            <geom class="hinge_collision" size="0.019 0.053" pos="-0.302 -0.061 0.114" quat="0.707388 0.706825 0 0" type="capsule" margin="0" mass="0.02"/>
            <geom class="hinge_collision" size="0.193 0.03 0.2" pos="-0.185 -0.015 0" type="box" margin="0" mass="0.2"/>
            <site name="hinge_site2" size="0.01" pos="-0.302 -0.128 0" group="3" rgba="0 1 0 1"/>
          </body>
        </body>
      </body>
      <body name="microwave" pos="-0.75 -0.025 1.6" quat="0.988771 0 0 0.149438">
        <inertial pos="-0.75 -0.025 1.6" quat="0.988771 0 0 0.149438" mass="0" diaginertia="0 0 0"/>
        <body name="microroot" childclass="microwave">
          <inertial pos="-0.0101667 0.00416667 0.187833" quat="0.574941 0.577849 0.408592 0.410592" mass="3" diaginertia="0.208241 0.206785 0.10027"/>
          <body name="microdoorroot" pos="-0.345 -0.176 0.192">
            <inertial pos="0.308846 -0.0398462 0" quat="0.522609 0.522612 0.476316 0.476319" mass="0.26" diaginertia="0.00978552 0.00687808 0.00329021"/>
            <joint name="microwave" range="-2.094 0"/>
            <geom class="micro_collision" size="0.02 0.13" pos="0.475 -0.108 0" type="capsule" margin="0" mass="0.02"/>
            <geom class="micro_collision" size="0.02 0.03" pos="0.475 -0.075 0.13" quat="0.707388 0.706825 0 0" type="capsule" margin="0" mass="0.02"/>
            <geom class="micro_collision" size="0.02 0.03" pos="0.475 -0.075 -0.13" quat="0.707388 0.706825 0 0" type="capsule" margin="0" mass="0.02"/>
            <geom class="micro_collision" size="0.259 0.024 0.185" pos="0.259 -0.026 0" type="box" margin="0" mass="0.2"/>
            <site name="microhandle_site" size="0.01" pos="0.475 -0.108 0" group="3" rgba="1 1 0 1"/>
          </body>
        </body>
      </body>
    </body>
    <body name="kettle" pos="-0.269 0.35 1.626">
      <inertial pos="-0.269 0.35 1.626" mass="0" diaginertia="0 0 0"/>
      <joint name="kettle" type="free"/>
      <body name="kettleroot" childclass="kettle">
        <inertial pos="-0.00286364 0 0.0683864" quat="0 0.708527 0 0.705684" mass="0.88" diaginertia="0.00871819 0.00703391 0.0062835"/>
        <geom class="kettle_collision" size="0.032 0.1" pos="0 0 0.259" quat="0.707388 0 0.706825 0" type="capsule" contype="2" margin="0" mass="0.02"/>
        <geom class="kettle_collision" size="0.023 0.06" pos="0.092 0 0.18" type="capsule" contype="2" margin="0" mass="0.02"/>
        <geom class="kettle_collision" size="0.023 0.06" pos="-0.092 0 0.18" type="capsule" contype="2" margin="0" mass="0.02"/>
        <geom class="kettle_collision" size="0.031 0.05" pos="-0.126 0 0.07" quat="0.431177 0 0.902268 0" type="capsule" contype="2" margin="0" mass="0.02"/>
        <geom class="kettle_collision" size="0.122 0.122 0.058" pos="0 0 0.058" type="box" contype="2" margin="0" mass="0.8"/>
        <site name="kettle_site" size="0.01" pos="0 0 0.259" group="3" rgba="1 0 0 1"/>
      </body>
    </body>
  </worldbody>

  <equality>
    <joint joint1="knob_Joint_1" joint2="bottom_right_burner" polycoef="0 174 0 0 0"/>
    <joint joint1="knob_Joint_2" joint2="bottom_left_burner" polycoef="0 174 0 0 0"/>
    <joint joint1="knob_Joint_3" joint2="top_right_burner" polycoef="0 174 0 0 0"/>
    <joint joint1="knob_Joint_4" joint2="top_left_burner" polycoef="0 174 0 0 0"/>
    <joint joint1="light_switch" joint2="light_joint" polycoef="0 14 0 0 0"/>
  </equality>

  <actuator>
    <general name="panda0_joint1" class="panda" joint="robot:panda0_joint1" ctrlrange="-2.9671 2.9671" forcerange="-87 87" gainprm="870" biasprm="0 -870"/>
    <general name="panda0_joint2" class="panda" joint="robot:panda0_joint2" ctrlrange="-1.8326 1.8326" forcerange="-87 87" gainprm="870" biasprm="0 -870"/>
    <general name="panda0_joint3" class="panda" joint="robot:panda0_joint3" ctrlrange="-2.9671 2.9671" forcerange="-87 87" gainprm="870" biasprm="0 -870"/>
    <general name="panda0_joint4" class="panda" joint="robot:panda0_joint4" ctrlrange="-3.1416 0" forcerange="-87 87" gainprm="870" biasprm="0 -870"/>
    <general name="panda0_joint5" class="panda" joint="robot:panda0_joint5" ctrlrange="-2.9671 2.9671" forcerange="-12 12" gainprm="120" biasprm="0 -120"/>
    <general name="panda0_joint6" class="panda" joint="robot:panda0_joint6" ctrlrange="-3.7525 2.1817" forcerange="-12 12" gainprm="120" biasprm="0 -120"/>
    <general name="panda0_joint7" class="panda" joint="robot:panda0_joint7" ctrlrange="-2.9671 2.9671" forcerange="-12 12" gainprm="120" biasprm="0 -120"/>
    <general name="r_gripper_finger_joint" class="panda_finger" joint="robot:panda0_finger_joint1" ctrlrange="0 0.04" forcerange="-70 70" gainprm="500" biasprm="0 -500"/>
    <general name="l_gripper_finger_joint" class="panda_finger" joint="robot:panda0_finger_joint2" ctrlrange="0 0.04" forcerange="-70 70" gainprm="500" biasprm="0 -500"/>
  </actuator>

  <keyframe>
    <key qpos="0.16 -1.76 1.84 -2.51 0.36 0.79 1.55 0 0 1.25561e-05 1.57437e-07 1.25561e-05 1.57437e-07 1.25561e-05 1.57437e-07 1.25561e-05 1.57437e-07 8.24417e-05 9.48283e-05 0 0 0 0 -0.269 0.35 1.61523 1 0 -3.51612e-05 0"/>
  </keyframe>
</mujoco>
