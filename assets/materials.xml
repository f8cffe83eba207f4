<!-- Every colour of the arena. Overlay arrow colours live in pe_mujoco/physics/render.py. -->
<mujoco>
  <asset>
    <texture name="floor_grid" type="2d" builtin="checker" rgb1="0.93 0.93 0.90"
             rgb2="0.86 0.86 0.83" mark="edge" markrgb="0.72 0.72 0.70" width="64" height="64"/>
    <texture name="sky" type="skybox" builtin="gradient" rgb1="0.85 0.88 0.92"
             rgb2="0.55 0.60 0.68" width="64" height="64"/>
    <!-- texrepeat is rewritten per scenario so one checker square is one cell. -->
    <material name="floor" texture="floor_grid" texrepeat="10 10" reflectance="0.15"/>
    <!-- Fast renders: texture sampling of the full-frame floor is most of a software-GL
         frame, so the floor turns plain and grid lines (drawn into the scene by the
         renderer, in this material's colour) mark the cells. -->
    <material name="floor_plain" rgba="0.91 0.91 0.88 1"/>
    <material name="grid_line" rgba="0.70 0.70 0.68 1"/>
    <material name="wall" rgba="0.45 0.45 0.50 1"/>
    <material name="pursuer" rgba="0.16 0.35 0.80 1" specular="0.3"/>
    <material name="evader" rgba="0.85 0.20 0.16 1" specular="0.3"/>
    <!-- Wheeled robots (body="diffdrive"): tyres and the heading marker on the deck. -->
    <material name="wheel" rgba="0.12 0.12 0.13 1"/>
    <material name="heading" rgba="0.97 0.96 0.90 1"/>
    <material name="static_obstacle" rgba="0.35 0.35 0.38 1"/>
    <material name="dynamic_obstacle" rgba="0.60 0.43 0.22 1"/>
  </asset>
</mujoco>
