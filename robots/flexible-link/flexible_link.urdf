<?xml version="1.0"?>
<!-- A motor-driven flexible arm: a hub and a 1 m aluminium-like bar (25 x 10 mm, rho = 2700
     kg/m^3) as a pseudo-rigid-body chain: a flex hinge at the middle of each of 10 equal
     pieces of the bar (x = 0.05, 0.15, ..., 0.95 m), each with the stiffness of its piece,
     EI / l (in flexible_link.toml). Between the hinges are the rigid segments seg1..seg9
     (0.1 m) and seg10 (the last 0.05 m); the first 0.05 m is clamped to the hub, whose inertial
     includes it. Hinges at the middles make the chain agree with the Euler-Bernoulli cantilever
     to second order (10 pieces: first mode and static sag within 1 %; hinges at the pieces'
     roots would be 9 % and 21 % off). The hinges' damping is in <dynamics>. Edit N, lengths
     and masses here; the joint origins give the lengths. -->
<robot name="flexible_link">
  <link name="base"/>
  <link name="hub">
    <inertial><origin xyz="0.000415 0 0"/><mass value="2.033750"/>
      <inertia ixx="0.010002" ixy="0" ixz="0" iyy="0.0100281" iyz="0" izz="0.0500295"/></inertial>
  </link>
  <joint name="motor" type="revolute">
    <parent link="base"/><child link="hub"/><origin xyz="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-3.14" upper="3.14" effort="200" velocity="10"/>
  </joint>
  <link name="seg1">
    <inertial><origin xyz="0.0500 0 0"/><mass value="0.067500"/>
      <inertia ixx="4.0781e-06" ixy="0" ixz="0" iyy="5.6813e-05" iyz="0" izz="5.9766e-05"/></inertial>
  </link>
  <joint name="flex1" type="revolute">
    <parent link="hub"/><child link="seg1"/><origin xyz="0.0500 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-0.5" upper="0.5" effort="100" velocity="10"/><dynamics damping="0.05" friction="0"/>
  </joint>
  <link name="seg2">
    <inertial><origin xyz="0.0500 0 0"/><mass value="0.067500"/>
      <inertia ixx="4.0781e-06" ixy="0" ixz="0" iyy="5.6813e-05" iyz="0" izz="5.9766e-05"/></inertial>
  </link>
  <joint name="flex2" type="revolute">
    <parent link="seg1"/><child link="seg2"/><origin xyz="0.1000 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-0.5" upper="0.5" effort="100" velocity="10"/><dynamics damping="0.05" friction="0"/>
  </joint>
  <link name="seg3">
    <inertial><origin xyz="0.0500 0 0"/><mass value="0.067500"/>
      <inertia ixx="4.0781e-06" ixy="0" ixz="0" iyy="5.6813e-05" iyz="0" izz="5.9766e-05"/></inertial>
  </link>
  <joint name="flex3" type="revolute">
    <parent link="seg2"/><child link="seg3"/><origin xyz="0.1000 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-0.5" upper="0.5" effort="100" velocity="10"/><dynamics damping="0.05" friction="0"/>
  </joint>
  <link name="seg4">
    <inertial><origin xyz="0.0500 0 0"/><mass value="0.067500"/>
      <inertia ixx="4.0781e-06" ixy="0" ixz="0" iyy="5.6813e-05" iyz="0" izz="5.9766e-05"/></inertial>
  </link>
  <joint name="flex4" type="revolute">
    <parent link="seg3"/><child link="seg4"/><origin xyz="0.1000 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-0.5" upper="0.5" effort="100" velocity="10"/><dynamics damping="0.05" friction="0"/>
  </joint>
  <link name="seg5">
    <inertial><origin xyz="0.0500 0 0"/><mass value="0.067500"/>
      <inertia ixx="4.0781e-06" ixy="0" ixz="0" iyy="5.6813e-05" iyz="0" izz="5.9766e-05"/></inertial>
  </link>
  <joint name="flex5" type="revolute">
    <parent link="seg4"/><child link="seg5"/><origin xyz="0.1000 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-0.5" upper="0.5" effort="100" velocity="10"/><dynamics damping="0.05" friction="0"/>
  </joint>
  <link name="seg6">
    <inertial><origin xyz="0.0500 0 0"/><mass value="0.067500"/>
      <inertia ixx="4.0781e-06" ixy="0" ixz="0" iyy="5.6813e-05" iyz="0" izz="5.9766e-05"/></inertial>
  </link>
  <joint name="flex6" type="revolute">
    <parent link="seg5"/><child link="seg6"/><origin xyz="0.1000 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-0.5" upper="0.5" effort="100" velocity="10"/><dynamics damping="0.05" friction="0"/>
  </joint>
  <link name="seg7">
    <inertial><origin xyz="0.0500 0 0"/><mass value="0.067500"/>
      <inertia ixx="4.0781e-06" ixy="0" ixz="0" iyy="5.6813e-05" iyz="0" izz="5.9766e-05"/></inertial>
  </link>
  <joint name="flex7" type="revolute">
    <parent link="seg6"/><child link="seg7"/><origin xyz="0.1000 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-0.5" upper="0.5" effort="100" velocity="10"/><dynamics damping="0.05" friction="0"/>
  </joint>
  <link name="seg8">
    <inertial><origin xyz="0.0500 0 0"/><mass value="0.067500"/>
      <inertia ixx="4.0781e-06" ixy="0" ixz="0" iyy="5.6813e-05" iyz="0" izz="5.9766e-05"/></inertial>
  </link>
  <joint name="flex8" type="revolute">
    <parent link="seg7"/><child link="seg8"/><origin xyz="0.1000 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-0.5" upper="0.5" effort="100" velocity="10"/><dynamics damping="0.05" friction="0"/>
  </joint>
  <link name="seg9">
    <inertial><origin xyz="0.0500 0 0"/><mass value="0.067500"/>
      <inertia ixx="4.0781e-06" ixy="0" ixz="0" iyy="5.6813e-05" iyz="0" izz="5.9766e-05"/></inertial>
  </link>
  <joint name="flex9" type="revolute">
    <parent link="seg8"/><child link="seg9"/><origin xyz="0.1000 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-0.5" upper="0.5" effort="100" velocity="10"/><dynamics damping="0.05" friction="0"/>
  </joint>
  <link name="seg10">
    <inertial><origin xyz="0.0250 0 0"/><mass value="0.033750"/>
      <inertia ixx="2.0391e-06" ixy="0" ixz="0" iyy="7.3125e-06" iyz="0" izz="8.7891e-06"/></inertial>
  </link>
  <joint name="flex10" type="revolute">
    <parent link="seg9"/><child link="seg10"/><origin xyz="0.1000 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-0.5" upper="0.5" effort="100" velocity="10"/><dynamics damping="0.05" friction="0"/>
  </joint>
  <link name="tip"/>
  <joint name="tip" type="fixed"><parent link="seg10"/><child link="tip"/><origin xyz="0.0500 0 0"/></joint>
</robot>
