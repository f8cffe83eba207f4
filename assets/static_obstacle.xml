<!-- A static obstacle: a world box filling one cell (placed by name at reset). -->
<mujoco model="static_obstacle">
  <worldbody>
    <geom name="box" type="box" size="0.5 0.5 0.4" pos="0 0 0.4" contype="1" conaffinity="1"
          condim="1" solref="0.01 1" material="static_obstacle"/>
  </worldbody>
</mujoco>
