<!-- A pursuer (DESIGN §5): a body on slide-x / slide-y joints, a sphere collider of radius
     0.3 (a right-angle chain move brings two centres to 0.707 apart, so the diameter stays
     below that) and a non-colliding cylinder visual. The position actuators' kp and kv are
     set from the mass and the grid-step duration (kp = m (5.8 / T)^2, critical damping). -->
<mujoco model="pursuer">
  <worldbody>
    <body name="agent" pos="0 0 0.3">
      <inertial pos="0 0 0" mass="1" diaginertia="0.036 0.036 0.036"/>
      <joint name="x" type="slide" axis="1 0 0"/>
      <joint name="y" type="slide" axis="0 1 0"/>
      <geom name="collider" type="sphere" size="0.3" contype="1" conaffinity="1"
            condim="1" solref="0.01 1" rgba="1 1 1 0" group="3"/>
      <geom name="visual" type="cylinder" size="0.3 0.25" contype="0" conaffinity="0"
            material="pursuer" group="1"/>
    </body>
  </worldbody>
  <actuator>
    <position name="x" joint="x" kp="1"/>
    <position name="y" joint="y" kp="1"/>
  </actuator>
</mujoco>
