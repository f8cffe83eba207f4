<!-- A dynamic obstacle: a mocap box moved cell to cell with interpolation every substep. -->
<mujoco model="dynamic_obstacle">
  <worldbody>
    <body name="block" mocap="true" pos="0 0 0.4">
      <geom name="box" type="box" size="0.45 0.45 0.4" contype="1" conaffinity="1"
            condim="1" solref="0.01 1" material="dynamic_obstacle"/>
    </body>
  </worldbody>
</mujoco>
