<!-- robosuite's Lift: a 0.8 x 0.8 m table with its top at z = 0.80 and a cube on it. The cube's half-size is
     set per episode by envs/lift.py (the size here is the mean); its mass stays that of the mean cube. -->
<mujoco model="lift">
  <worldbody>
    <geom name="floor" type="plane" size="2 2 0.1" rgba="0.3 0.3 0.3 1" contype="0" conaffinity="0"/>
    <geom name="table_visual" type="box" size="0.4 0.4 0.4" pos="0 0 0.4" rgba="0.6 0.5 0.4 1" contype="0" conaffinity="0"/>
    <!-- the table top as a plane: box-plane contacts are far cheaper in MJX than box-box -->
    <geom name="table" type="plane" size="0.4 0.4 0.01" pos="0 0 0.8" contype="1" conaffinity="1" friction="1 0.005 0.0001"/>
    <body name="cube" pos="0 0 0.821">
      <freejoint name="cube"/>
      <geom name="cube" type="box" size="0.021 0.021 0.021" density="1000" rgba="0.8 0.1 0.1 1"
            contype="1" conaffinity="1" friction="1 0.005 0.0001"/>
    </body>
  </worldbody>
</mujoco>
