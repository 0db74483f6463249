<!-- robosuite's NutAssemblySquare: a table with its top at z = 0.82, a square peg fixed through it and a square
     nut of five boxes (four sides and a handle) whose frame sits at the centre of its ring; its material (density,
     friction, contact softness: robosuite's) is SquareConfig.nut_material. -->
<mujoco model="square">
  <worldbody>
    <geom name="floor" type="plane" size="2 2 0.1" rgba="0.3 0.3 0.3 1" contype="0" conaffinity="0"/>
    <geom name="table_visual" type="box" size="0.4 0.4 0.41" pos="0 0 0.41" rgba="0.6 0.5 0.4 1" contype="0" conaffinity="0"/>
    <geom name="table" type="plane" size="0.4 0.4 0.01" pos="0 0 0.82" contype="1" conaffinity="1" friction="1 0.005 0.0001"/>
    <geom name="peg" type="box" size="0.016 0.016 0.1" pos="0.23 0.10 0.85" rgba="0.5 0.5 0.55 1" contype="1" conaffinity="1"/>
    <body name="nut" pos="-0.11 0.17 0.85">
      <freejoint name="nut"/>
      <geom name="nut_side_px" type="box" size="0.0105 0.04375 0.01" pos="0.03325 0 0" rgba="0.7 0.55 0.2 1" contype="1" conaffinity="1"/>
      <geom name="nut_side_nx" type="box" size="0.0105 0.04375 0.01" pos="-0.03325 0 0" rgba="0.7 0.55 0.2 1" contype="1" conaffinity="1"/>
      <geom name="nut_side_py" type="box" size="0.03125 0.0105 0.01" pos="0 0.03325 0" rgba="0.7 0.55 0.2 1" contype="1" conaffinity="1"/>
      <geom name="nut_side_ny" type="box" size="0.03125 0.0105 0.01" pos="0 -0.03325 0" rgba="0.7 0.55 0.2 1" contype="1" conaffinity="1"/>
      <geom name="nut_handle" type="box" size="0.02525 0.015875 0.01" pos="0.054 0 0" rgba="0.7 0.55 0.2 1" contype="1" conaffinity="1"/>
    </body>
  </worldbody>
  <contact>
    <!-- the hand box stays above the handle: only the finger pads touch the nut -->
    <exclude body1="hand" body2="nut"/>
  </contact>
</mujoco>
