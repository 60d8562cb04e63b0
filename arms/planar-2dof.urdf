<?xml version="1.0"?>
<!-- Planar 2R arm, both joint axes horizontal (y): m1 = 1.2 kg, m2 = 0.8 kg, l1 = 0.30 m,
     centres of mass 0.15 m and 0.12 m from the joints, moments about the centres (y) 0.010
     and 0.004 kg m^2. -->
<robot name="planar-2dof">
  <link name="base">
    <inertial><origin xyz="0 0 0"/><mass value="5.0"/><inertia ixx="0.05" ixy="0" ixz="0" iyy="0.05" iyz="0" izz="0.05"/></inertial>
  </link>
  <joint name="shoulder" type="revolute">
    <parent link="base"/><child link="upper"/>
    <origin xyz="0 0 0.2"/><axis xyz="0 1 0"/>
    <limit lower="-3.1" upper="3.1" effort="50" velocity="5"/>
  </joint>
  <link name="upper">
    <inertial><origin xyz="0.15 0 0"/><mass value="1.2"/><inertia ixx="0.001" ixy="0" ixz="0" iyy="0.010" iyz="0" izz="0.010"/></inertial>
  </link>
  <joint name="elbow" type="revolute">
    <parent link="upper"/><child link="fore"/>
    <origin xyz="0.30 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-3.1" upper="3.1" effort="30" velocity="5"/>
  </joint>
  <link name="fore">
    <inertial><origin xyz="0.12 0 0"/><mass value="0.8"/><inertia ixx="0.0005" ixy="0" ixz="0" iyy="0.004" iyz="0" izz="0.004"/></inertial>
  </link>
</robot>
