<!-- robosuite's PickPlaceCan: two bins (floors at z = 0.82, walls 0.1 m high; bin 2 split into four
     compartments) and a can. The can is a 12-sided convex prism of the can's radius and height: MJX has no
     cylinder-box collision, and a capsule would not stand. Bin 1 holds the can at the start; success is the
     can in bin 2's far quadrant. -->
<mujoco model="can">
  <default>
    <default class="bin">
      <!-- walls touch only the can (contype bit 2): the robot's pads and hand (bit 1) pass over them -->
      <geom rgba="0.55 0.4 0.3 1" contype="2" conaffinity="2" friction="1 0.005 0.0001"/>
    </default>
  </default>
  <asset>
    <mesh name="can" vertex="0.02500 0.00000 -0.04000 0.02165 0.01250 -0.04000 0.01250 0.02165 -0.04000 0.00000 0.02500 -0.04000 -0.01250 0.02165 -0.04000 -0.02165 0.01250 -0.04000 -0.02500 0.00000 -0.04000 -0.02165 -0.01250 -0.04000 -0.01250 -0.02165 -0.04000 -0.00000 -0.02500 -0.04000 0.01250 -0.02165 -0.04000 0.02165 -0.01250 -0.04000 0.02500 0.00000 0.04000 0.02165 0.01250 0.04000 0.01250 0.02165 0.04000 0.00000 0.02500 0.04000 -0.01250 0.02165 0.04000 -0.02165 0.01250 0.04000 -0.02500 0.00000 0.04000 -0.02165 -0.01250 0.04000 -0.01250 -0.02165 0.04000 -0.00000 -0.02500 0.04000 0.01250 -0.02165 0.04000 0.02165 -0.01250 0.04000"/>
  </asset>
  <worldbody>
    <geom name="floor" type="plane" size="2 2 0.1" rgba="0.3 0.3 0.3 1" contype="0" conaffinity="0"/>
    <geom name="table_visual" type="box" size="0.3 0.55 0.41" pos="0.1 0.015 0.41" rgba="0.6 0.5 0.4 1" contype="0" conaffinity="0"/>
    <!-- both bins' floors in one plane -->
    <geom name="bin_floor" type="plane" size="0.3 0.55 0.01" pos="0.1 0.015 0.82" contype="1" conaffinity="1" friction="1 0.005 0.0001"/>
    <geom name="bin1_xlo" type="box" size="0.005 0.245 0.05" pos="-0.0950 -0.2500 0.870" class="bin"/>
    <geom name="bin1_xhi" type="box" size="0.005 0.245 0.05" pos="0.2950 -0.2500 0.870" class="bin"/>
    <geom name="bin1_ylo" type="box" size="0.195 0.005 0.05" pos="0.1000 -0.4950 0.870" class="bin"/>
    <geom name="bin1_yhi" type="box" size="0.195 0.005 0.05" pos="0.1000 -0.0050 0.870" class="bin"/>
    <geom name="bin2_xlo" type="box" size="0.005 0.245 0.05" pos="-0.0950 0.2800 0.870" class="bin"/>
    <geom name="bin2_xhi" type="box" size="0.005 0.245 0.05" pos="0.2950 0.2800 0.870" class="bin"/>
    <geom name="bin2_ylo" type="box" size="0.195 0.005 0.05" pos="0.1000 0.0350 0.870" class="bin"/>
    <geom name="bin2_yhi" type="box" size="0.195 0.005 0.05" pos="0.1000 0.5250 0.870" class="bin"/>
    <!-- robosuite's bin 2 is split into four compartments by two crossing dividers as high as its walls -->
    <geom name="bin2_x_divider" type="box" size="0.195 0.01 0.05" pos="0.1000 0.2800 0.870" class="bin"/>
    <geom name="bin2_y_divider" type="box" size="0.01 0.245 0.05" pos="0.1000 0.2800 0.870" class="bin"/>
    <body name="can" pos="0.1 -0.25 0.861">
      <freejoint name="can"/>
      <!-- density, friction and contact parameters: CanConfig.can_material -->
      <geom name="can" type="mesh" mesh="can" rgba="0.8 0.2 0.2 1" contype="3" conaffinity="3"/>
    </body>
  </worldbody>
  <contact>
    <exclude body1="hand" body2="can"/>
  </contact>
</mujoco>
