<?xml version="1.0"?>
<!-- Primary arm of the paper's 3-dof example; see arms/README.md for how its inertials were obtained. -->
<robot name="chen-yao-3dof">
  <link name="base">
    <inertial><origin xyz="0 0 0.05"/><mass value="2.0"/><inertia ixx="4e-3" ixy="0" ixz="0" iyy="4e-3" iyz="0" izz="4e-3"/></inertial>
  </link>
  <joint name="j1" type="revolute">
    <parent link="base"/><child link="link1"/>
    <origin xyz="0 0 0.1"/><axis xyz="0 0 1"/>
    <limit lower="-3.1" upper="3.1" effort="20" velocity="10"/>
  </joint>
  <link name="link1">
    <inertial><origin xyz="0 0 0.02"/><mass value="0.5"/><inertia ixx="6e-4" ixy="0" ixz="0" iyy="6e-4" iyz="0" izz="8.930665e-4"/></inertial>
  </link>
  <joint name="j2" type="revolute">
    <parent link="link1"/><child link="link2"/>
    <origin xyz="0 0 0.05"/><axis xyz="0 1 0"/>
    <limit lower="-3.1" upper="3.1" effort="20" velocity="10"/>
  </joint>
  <link name="link2">
    <inertial><origin xyz="0 -0.0267 0.05"/><mass value="0.15"/><inertia ixx="2.8e-4" ixy="0" ixz="0" iyy="2.25e-4" iyz="-2.5e-7" izz="1e-4"/></inertial>
  </link>
  <joint name="j3" type="revolute">
    <parent link="link2"/><child link="link3"/>
    <origin xyz="0 0 0.2"/><axis xyz="0 1 0"/>
    <limit lower="-4.0" upper="4.0" effort="20" velocity="10"/>
  </joint>
  <link name="link3">
    <inertial><origin xyz="0 0 0.125"/><mass value="0.16"/><inertia ixx="2.2e-3" ixy="0" ixz="0" iyy="1.5e-3" iyz="9e-4" izz="9e-4"/></inertial>
  </link>
</robot>
