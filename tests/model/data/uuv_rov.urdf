<?xml version="1.0"?>
<!-- A small ROV with a one-joint arm in UUV Simulator's dialect, written by hand for the import tests.
     Frames are URDF's (FLU); the hydrodynamic matrices are UUV Simulator's (FRD, damping as negative
     Fossen derivatives); the centre of buoyancy is relative to the centre of gravity. -->
<robot name="uuv_rov">
  <link name="base_link">
    <inertial>
      <origin xyz="0.01 0.02 -0.03" rpy="0 0 0"/>
      <mass value="20.0"/>
      <inertia ixx="2.0" ixy="0.1" ixz="0.2" iyy="2.5" iyz="0.3" izz="3.0"/>
    </inertial>
    <collision name="hull">
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.8 0.6 0.4"/></geometry>
    </collision>
  </link>
  <link name="arm_link">
    <inertial>
      <origin xyz="0.1 0 0" rpy="0 0 0"/>
      <mass value="2.0"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.02"/>
    </inertial>
    <collision>
      <origin xyz="0.1 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.03" length="0.2"/></geometry>
    </collision>
  </link>
  <link name="tool">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.5"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/>
    </inertial>
  </link>
  <link name="thruster_0"/>
  <link name="thruster_1"/>
  <joint name="shoulder" type="revolute">
    <parent link="base_link"/>
    <child link="arm_link"/>
    <origin xyz="0.4 0 -0.2" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.0" upper="1.5" effort="30" velocity="1"/>
  </joint>
  <joint name="tool_joint" type="fixed">
    <parent link="arm_link"/>
    <child link="tool"/>
    <origin xyz="0.2 0 0" rpy="0 0 0"/>
  </joint>
  <joint name="thruster_0_joint" type="continuous">
    <parent link="base_link"/>
    <child link="thruster_0"/>
    <origin xyz="-0.4 0.2 0.1" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
  </joint>
  <joint name="thruster_1_joint" type="continuous">
    <parent link="base_link"/>
    <child link="thruster_1"/>
    <origin xyz="0 0 0.15" rpy="0 0 1.5707963267948966"/>
    <axis xyz="1 0 0"/>
  </joint>
  <gazebo>
    <plugin name="uuv_plugin" filename="libuuv_underwater_object_ros_plugin.so">
      <fluid_density>1028.0</fluid_density>
      <flow_velocity_topic>hydrodynamics/current_velocity</flow_velocity_topic>
      <link name="base_link">
        <neutrally_buoyant>0</neutrally_buoyant>
        <volume>0.02</volume>
        <center_of_buoyancy>0 0 0.05</center_of_buoyancy>
        <hydrodynamic_model>
          <type>fossen</type>
          <added_mass>
            10 0 0 0 0 0
            0 12 0 0 0 0.5
            0 0 14 0 -0.4 0
            0 0 0 1 0 0
            0 0 -0.4 0 2 0
            0 0.5 0 0 0 3
          </added_mass>
          <linear_damping>-20 -25 -30 -4 -5 -6</linear_damping>
          <quadratic_damping>-100 -120 -140 -7 -8 -9</quadratic_damping>
        </hydrodynamic_model>
      </link>
      <link name="arm_link">
        <volume>0.001</volume>
        <center_of_buoyancy>0 0 0</center_of_buoyancy>
        <hydrodynamic_model>
          <type>fossen</type>
          <added_mass>
            0.2 0 0 0 0 0
            0 1.0 0 0 0 0.1
            0 0 1.0 0 -0.1 0
            0 0 0 0 0 0
            0 0 -0.1 0 0.01 0
            0 0.1 0 0 0 0.01
          </added_mass>
          <linear_damping>
            -1 0 0 0 0 0
            0 -2 0 0 0 -0.2
            0 0 -2 0 0 0
            0 0 0 -0.1 0 0
            0 0 0 0 -0.3 0
            0 -0.2 0 0 0 -0.3
          </linear_damping>
          <quadratic_damping>-5 -6 -7 -0.1 -0.2 -0.3</quadratic_damping>
        </hydrodynamic_model>
      </link>
    </plugin>
  </gazebo>
  <gazebo>
    <plugin name="thruster_0_thruster" filename="libuuv_thruster_ros_plugin.so">
      <linkName>thruster_0</linkName>
      <jointName>thruster_0_joint</jointName>
      <thrustMin>-40</thrustMin>
      <thrustMax>50</thrustMax>
      <dynamics><type>FirstOrder</type><timeConstant>0.05</timeConstant></dynamics>
      <conversion><type>Basic</type><rotorConstant>0.0001</rotorConstant></conversion>
    </plugin>
  </gazebo>
  <gazebo>
    <plugin name="thruster_1_thruster" filename="libuuv_thruster_ros_plugin.so">
      <linkName>thruster_1</linkName>
      <jointName>thruster_1_joint</jointName>
      <thrustMin>-30</thrustMin>
      <thrustMax>30</thrustMax>
      <dynamics><type>ZeroOrder</type></dynamics>
      <conversion><type>Basic</type><rotorConstant>0.0001</rotorConstant></conversion>
    </plugin>
  </gazebo>
</robot>
