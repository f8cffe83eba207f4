<!-- The arena of DESIGN §5: options, look, floor, light and cameras. One cell = 1 m; cell
     (x, y) is centred at world (x, y). The Python side sizes the floor, walls and cameras to
     the scenario by name and attaches agents and obstacles from the piece files. -->
<mujoco model="pursuit_evasion_arena">
  <compiler angle="radian" autolimits="true"/>
  <!-- implicitfast + 5 ms, gravity irrelevant (agents slide in the plane). -->
  <option timestep="0.005" integrator="implicitfast" gravity="0 0 -9.81">
    <!-- Static obstacles are world geoms moved at every reset; the mid-phase tree of the
         world body is built at compile time and would keep colliding with the old places. -->
    <flag midphase="disable"/>
  </option>
  <size memory="4M"/>
  <visual>
    <global offwidth="1920" offheight="1920" fovy="45"/>
    <quality shadowsize="2048" offsamples="0"/>
    <headlight ambient="0.3 0.3 0.3" diffuse="0.35 0.35 0.35" specular="0.05 0.05 0.05"/>
    <map znear="0.01" zfar="200"/>
  </visual>
  <include file="materials.xml"/>
  <default>
    <!-- Frictionless single-dimension contacts, stiff but critically damped. -->
    <geom condim="1" solref="0.01 1" contype="0" conaffinity="0"/>
    <default class="collider">
      <geom contype="1" conaffinity="1" group="3"/>
    </default>
    <default class="visual">
      <geom contype="0" conaffinity="0" group="1"/>
    </default>
  </default>
  <worldbody>
    <light name="sun" directional="true" pos="0 0 30" dir="0.2 0.3 -1" castshadow="true"
           diffuse="0.4 0.4 0.4"/>
    <!-- Floor sized by name; excluded from contacts (contype = conaffinity = 0). -->
    <!-- The third size is the render tiling of the plane: one tile per cell. -->
    <geom name="floor" type="plane" size="10 10 1" material="floor" contype="0"
          conaffinity="0" group="0"/>
    <!-- Walls sized and placed by name. A sphere against an axis-aligned wall is exactly the
         limit of the slide joint at (wall face - radius), so the agents' joint ranges hold
         them in and the wall boxes only show; box-sphere collision against four arena-long
         boxes cost 40 % of each physics step. -->
    <geom name="wall_north" class="visual" type="box" size="1 0.25 0.4" material="wall"
          group="0"/>
    <geom name="wall_south" class="visual" type="box" size="1 0.25 0.4" material="wall"
          group="0"/>
    <geom name="wall_east" class="visual" type="box" size="0.25 1 0.4" material="wall"
          group="0"/>
    <geom name="wall_west" class="visual" type="box" size="0.25 1 0.4" material="wall"
          group="0"/>
    <!-- Orthographic map view: fovy is the visible height in metres, sized per scenario. -->
    <camera name="top" pos="0 0 30" xyaxes="1 0 0 0 1 0" projection="orthographic" fovy="22"/>
    <camera name="perspective" pos="0 -20 20" xyaxes="1 0 0 0 0.7 0.7" fovy="45"/>
  </worldbody>
</mujoco>
