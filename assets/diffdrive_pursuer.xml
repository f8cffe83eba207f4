<!-- A pursuer robot (body="diffdrive", DESIGN §5): a two-wheeled differential-drive robot on
     the floor, under gravity. The chassis frame sits on the wheel axle, half-way between the
     wheels, so turning on the spot leaves its xy (what the discretisation layer reads) where
     it is. Contact bits: 1 = agent colliders, walls and obstacles; 2 = the floor against
     wheels and skids, so floor contacts never touch the agent-agent ones.
     Physical values: chassis 1 kg, wheels 0.05 kg, wheel radius 0.1 m, track 0.4 m, rubber
     on floor mu = 1, motors 0.6 N m at the wheel, velocity servos (kv set in Python). -->
<mujoco model="diffdrive_pursuer">
  <worldbody>
    <!-- Axle height = wheel radius. -->
    <body name="agent" pos="0 0 0.1">
      <freejoint name="root"/>
      <!-- A 0.27 m disc-like chassis of 1 kg with its centre of mass on the axle. -->
      <inertial pos="0 0 0" mass="1" diaginertia="0.02 0.02 0.036"/>
      <!-- The agent collider: the radius of the holonomic bodies, so the chain-move geometry
           of DESIGN §5 holds; centred on the axle, level with every other robot's. -->
      <geom name="collider" type="sphere" size="0.3" contype="1" conaffinity="1"
            condim="1" solref="0.01 1" rgba="1 1 1 0" group="3"/>
      <!-- Front and back skids: frictionless points that keep the chassis level. A softer
           contact than the wheels' lets the wheels carry most of the weight (traction). -->
      <geom name="skid_front" type="sphere" size="0.03" pos="0.2 0 -0.07" contype="0"
            conaffinity="2" condim="1" solref="0.05 1" rgba="1 1 1 0" group="3"/>
      <geom name="skid_back" type="sphere" size="0.03" pos="-0.2 0 -0.07" contype="0"
            conaffinity="2" condim="1" solref="0.05 1" rgba="1 1 1 0" group="3"/>
      <geom name="visual" type="cylinder" size="0.27 0.07" pos="0 0 0.1" contype="0"
            conaffinity="0" material="pursuer" group="1"/>
      <!-- The heading marker: a pale nose on the deck, pointing along the chassis +x. -->
      <geom name="nose" type="box" size="0.09 0.045 0.012" pos="0.15 0 0.175" contype="0"
            conaffinity="0" material="heading" group="1"/>
      <body name="wheel_left" pos="0 0.2 0">
        <!-- Positive rotation about +y rolls the robot forward (+x). -->
        <joint name="wheel_left" type="hinge" axis="0 1 0" armature="0.0001"/>
        <inertial pos="0 0 0" mass="0.05" diaginertia="0.000125 0.00025 0.000125"/>
        <!-- A sphere touches the floor in one point below the hub, like a thin tyre. -->
        <geom name="tyre_left" type="sphere" size="0.1" contype="0" conaffinity="2"
              condim="3" friction="1 0.005 0.0001" solref="0.01 1" rgba="1 1 1 0" group="3"/>
        <geom name="rim_left" type="cylinder" size="0.1 0.02" zaxis="0 1 0" contype="0"
              conaffinity="0" material="wheel" group="1"/>
      </body>
      <body name="wheel_right" pos="0 -0.2 0">
        <joint name="wheel_right" type="hinge" axis="0 1 0" armature="0.0001"/>
        <inertial pos="0 0 0" mass="0.05" diaginertia="0.000125 0.00025 0.000125"/>
        <geom name="tyre_right" type="sphere" size="0.1" contype="0" conaffinity="2"
              condim="3" friction="1 0.005 0.0001" solref="0.01 1" rgba="1 1 1 0" group="3"/>
        <geom name="rim_right" type="cylinder" size="0.1 0.02" zaxis="0 1 0" contype="0"
              conaffinity="0" material="wheel" group="1"/>
      </body>
    </body>
  </worldbody>
  <actuator>
    <!-- Wheel-speed servos: torque = kv (ctrl - wheel speed), limited to the motor's torque;
         ctrl is the commanded wheel speed in rad/s. -->
    <velocity name="wheel_left" joint="wheel_left" kv="0.5" forcerange="-0.35 0.35"
              ctrlrange="-40 40"/>
    <velocity name="wheel_right" joint="wheel_right" kv="0.5" forcerange="-0.35 0.35"
              ctrlrange="-40 40"/>
  </actuator>
</mujoco>
