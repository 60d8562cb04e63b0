<?xml version="1.0"?>
<!-- An articulated arm: vertical waist (joint 1), horizontal shoulder and elbow (joints 2, 3).
     Links are aluminium tubes (density 2700 kg/m^3) with the motors' and gears' masses
     lumped at the joints:
       turret:    cylinder r = 0.08 m, h = 0.12 m, 3.0 kg, shoulder on the waist axis;
       upper arm: tube 0.35 m, 2.4 kg, centre 0.16 m from the shoulder;
       forearm:   tube 0.30 m, 1.3 kg, centre 0.12 m from the elbow.
     Centres of mass lie in each link's x-z plane, so M_p(1,2) = M_p(1,3) = 0 at every posture. -->
<robot name="articulated-3dof">
  <link name="base">
    <inertial><origin xyz="0 0 0.05"/><mass value="8.0"/><inertia ixx="0.06" ixy="0" ixz="0" iyy="0.06" iyz="0" izz="0.08"/></inertial>
  </link>
  <joint name="waist" type="revolute">
    <parent link="base"/><child link="turret"/>
    <origin xyz="0 0 0.10"/><axis xyz="0 0 1"/>
    <limit lower="-3.1" upper="3.1" effort="80" velocity="3"/>
  </joint>
  <link name="turret">
    <inertial><origin xyz="0 0 0.06"/><mass value="3.0"/><inertia ixx="0.0084" ixy="0" ixz="0" iyy="0.0084" iyz="0" izz="0.0096"/></inertial>
  </link>
  <joint name="shoulder" type="revolute">
    <parent link="turret"/><child link="upper_arm"/>
    <origin xyz="0 0 0.12"/><axis xyz="0 1 0"/>
    <limit lower="-2.0" upper="2.0" effort="80" velocity="3"/>
  </joint>
  <link name="upper_arm">
    <inertial><origin xyz="0.16 0 0"/><mass value="2.4"/><inertia ixx="0.0012" ixy="0" ixz="0" iyy="0.0252" iyz="0" izz="0.0252"/></inertial>
  </link>
  <joint name="elbow" type="revolute">
    <parent link="upper_arm"/><child link="forearm"/>
    <origin xyz="0.35 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-2.5" upper="2.5" effort="40" velocity="3"/>
  </joint>
  <link name="forearm">
    <inertial><origin xyz="0.12 0 0"/><mass value="1.3"/><inertia ixx="0.0005" ixy="0" ixz="0" iyy="0.0099" iyz="0" izz="0.0099"/></inertial>
  </link>
</robot>
