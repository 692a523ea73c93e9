<?xml version="1.0"?>
<!-- BlueROV2 Heavy with a Reach Alpha 5 arm: a uvms description written from published numbers
     (this file is the output of tools/make_bluerov2_alpha5.py; edit that script, not this file).
     Frames: URDF (FLU: x forward, y left, z up); uvms turns them to FRD when it loads the file.
     Sources:
     [vB] von Benzon, Sorensen, Uth, Jouffroy, Liniger, Pedersen, An Open-Source Benchmark Simulator:
          Control of a BlueROV2 Underwater Robot, J. Mar. Sci. Eng. 10(12):1898, 2022,
          doi:10.3390/jmse10121898 (the BlueROV2 Heavy, identified in a tank).
     [BR] Blue Robotics, BlueROV2 Heavy configuration (8 x T200: 4 horizontal at 45 deg, 4 vertical); the
          thruster positions and directions of the BlueROV2 Heavy model of the open-source 'blue'
          project (Robotic Decision Making Lab, Oregon State University).
     [T200] Blue Robotics, T200 Public Performance Data 10-20 V, September 2019 (at 16 V: 5.245 kgf
          forward at 1900 us, 4.069 kgf reverse at 1100 us).
     [A5] Reach Robotics, Alpha 5 datasheet: link masses, principal moments, buoyancy volumes; the
          arm's joint origins and axes (they agree with the datasheet's DH parameters: 46.2 mm base
          height, 20 mm offsets, 150.7 mm upper arm); effort 9 N m.
     [est] uvms estimates (tools/make_bluerov2_alpha5.py): the arm links' centres and hydrodynamics
          (slender cylinders of the datasheet volume along each link: C_A = 1 across, 0.1 along;
          C_D = 1.1 across, 1.0 along), the jaw, the mount, the camera. -->
<robot name="bluerov2-heavy-alpha5">
  <!-- the BlueROV2 Heavy: m = 13.5 kg, I = diag(0.26, 0.23, 0.37) kg m^2 about the CG, r_G = 0
       [vB]; collision box 457.1 x 575.0 x 253.9 mm (the overall size) -->
  <link name="base_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="13.5"/>
      <inertia ixx="0.26" ixy="0" ixz="0" iyy="0.23" iyz="0" izz="0.37"/>
    </inertial>
    <visual name="hull">
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.4571 0.575 0.2539"/></geometry>
    </visual>
    <collision name="hull">
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.4571 0.575 0.2539"/></geometry>
    </collision>
  </link>
  <!-- the arm mount below the bow: (0.19, 0, 0.12) m FRD = (0.19, 0, -0.12) FLU, rolled by pi so
       the arm hangs down [est] -->
  <joint name="arm_mount" type="fixed">
    <parent link="base_link"/>
    <child link="arm_base"/>
    <origin xyz="0.19 0 -0.12" rpy="3.1415926535897931 0 0"/>
  </joint>
  <!-- arm_base: 0.234 kg, 0.157 L, principal moments 45 393.9 398 kg mm^2 [A5]; centre at the middle of the segment to -0.1048 0 0 m [est] -->
  <link name="arm_base">
    <inertial>
      <origin xyz="-0.0524 0 0" rpy="0 0 0"/>
      <mass value="0.234"/>
      <inertia ixx="4.5e-05" ixy="0" ixz="0" iyy="0.000398" iyz="0" izz="0.0003939"/>
    </inertial>
    <visual name="arm_base">
      <origin xyz="-0.0524 0 0" rpy="0 -1.570796327 0"/>
      <geometry><cylinder radius="0.02184" length="0.1048"/></geometry>
    </visual>
    <collision name="arm_base">
      <origin xyz="-0.0524 0 0" rpy="0 -1.570796327 0"/>
      <geometry><cylinder radius="0.02184" length="0.1048"/></geometry>
    </collision>
  </link>
  <!-- arm_link1: 0.161 kg, 0.032 L, principal moments 44 109.5 122.4 kg mm^2 [A5]; centre at the middle of the segment to -0.02 0 0.033 m [est] -->
  <link name="arm_link1">
    <inertial>
      <origin xyz="-0.01 0 0.0165" rpy="0 0 0"/>
      <mass value="0.161"/>
      <inertia ixx="9.19043e-05" ixy="0" ixz="2.90329e-05" iyy="0.0001224" iyz="0" izz="6.15957e-05"/>
    </inertial>
    <visual name="arm_link1">
      <origin xyz="-0.01 0 0.0165" rpy="0 -0.5448639155 0"/>
      <geometry><cylinder radius="0.01625" length="0.03859"/></geometry>
    </visual>
    <collision name="arm_link1">
      <origin xyz="-0.01 0 0.0165" rpy="0 -0.5448639155 0"/>
      <geometry><cylinder radius="0.01625" length="0.03859"/></geometry>
    </collision>
  </link>
  <!-- arm_link2: 0.38 kg, 0.218 L, principal moments 82.7 847.1 868.5 kg mm^2 [A5]; centre at the middle of the segment to -0.04 0 -0.1453 m [est] -->
  <link name="arm_link2">
    <inertial>
      <origin xyz="-0.02 0 -0.07265" rpy="0 0 0"/>
      <mass value="0.38"/>
      <inertia ixx="0.00079325" ixy="0" ixz="-0.000195609" iyy="0.0008685" iyz="0" izz="0.00013655"/>
    </inertial>
    <visual name="arm_link2">
      <origin xyz="-0.02 0 -0.07265" rpy="0 -2.87295453 0"/>
      <geometry><cylinder radius="0.02146" length="0.1507"/></geometry>
    </visual>
    <collision name="arm_link2">
      <origin xyz="-0.02 0 -0.07265" rpy="0 -2.87295453 0"/>
      <geometry><cylinder radius="0.02146" length="0.1507"/></geometry>
    </collision>
  </link>
  <!-- arm_link3: 0.142 kg, 0.032 L, principal moments 40.7 63.6 75.2 kg mm^2 [A5]; centre at the middle of the segment to 0.02 0 0.033 m [est] -->
  <link name="arm_link3">
    <inertial>
      <origin xyz="0.01 0 0.0165" rpy="0 0 0"/>
      <mass value="0.142"/>
      <inertia ixx="5.74482e-05" ixy="0" ixz="-1.01504e-05" iyy="7.52e-05" iyz="0" izz="4.68518e-05"/>
    </inertial>
    <visual name="arm_link3">
      <origin xyz="0.01 0 0.0165" rpy="0 0.5448639155 0"/>
      <geometry><cylinder radius="0.01625" length="0.03859"/></geometry>
    </visual>
    <collision name="arm_link3">
      <origin xyz="0.01 0 0.0165" rpy="0 0.5448639155 0"/>
      <geometry><cylinder radius="0.01625" length="0.03859"/></geometry>
    </collision>
  </link>
  <!-- arm_link4: 0.355 kg, 0.134 L, principal moments 62.6 615.9 625.3 kg mm^2 [A5]; centre at the middle of the segment to 0 0 0.09975 m [est] -->
  <link name="arm_link4">
    <inertial>
      <origin xyz="0 0 0.049875" rpy="0 0 0"/>
      <mass value="0.355"/>
      <inertia ixx="0.0006159" ixy="0" ixz="0" iyy="0.0006253" iyz="0" izz="6.26e-05"/>
    </inertial>
    <visual name="arm_link4">
      <origin xyz="0 0 0.049875" rpy="0 0 0"/>
      <geometry><cylinder radius="0.02068" length="0.09975"/></geometry>
    </visual>
    <collision name="arm_link4">
      <origin xyz="0 0 0.049875" rpy="0 0 0"/>
      <geometry><cylinder radius="0.02068" length="0.09975"/></geometry>
    </collision>
  </link>
  <joint name="axis_e" type="revolute">
    <parent link="arm_base"/>
    <child link="arm_link1"/>
    <origin xyz="0 0 0.014" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="0" upper="6.3" effort="9" velocity="0.5"/>
  </joint>
  <joint name="axis_d" type="revolute">
    <parent link="arm_link1"/>
    <child link="arm_link2"/>
    <origin xyz="-0.02 0 0.033" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="0" upper="3.8" effort="9" velocity="0.5"/>
  </joint>
  <joint name="axis_c" type="revolute">
    <parent link="arm_link2"/>
    <child link="arm_link3"/>
    <origin xyz="-0.04 0 -0.1453" rpy="0 0 3.1415926535897931"/>
    <axis xyz="0 1 0"/>
    <limit lower="0" upper="3.5" effort="9" velocity="0.5"/>
  </joint>
  <joint name="axis_b" type="revolute">
    <parent link="arm_link3"/>
    <child link="arm_link4"/>
    <origin xyz="0.02 0 0.033" rpy="0 0 2.0943900000000002"/>
    <axis xyz="0 0 -1"/>
    <limit lower="0" upper="6.2" effort="9" velocity="0.5"/>
  </joint>
  <!-- the jaw (a fixed tool frame at the tool centre of the standard jaws [A5]): 0.133 kg (body 0.023
       kg and two 0.055 kg fingers, as the open-source alpha description lumps them), 0.02 L, a
       40 x 60 x 60 mm box [est] -->
  <joint name="jaw_mount" type="fixed">
    <parent link="arm_link4"/>
    <child link="jaw"/>
    <origin xyz="0 0 0.09975" rpy="0 0 0"/>
  </joint>
  <link name="jaw">
    <inertial>
      <origin xyz="0 0 0.03" rpy="0 0 0"/>
      <mass value="0.133"/>
      <inertia ixx="7.98e-05" ixy="0" ixz="0" iyy="5.76333e-05" iyz="0" izz="5.76333e-05"/>
    </inertial>
    <visual name="jaw">
      <origin xyz="0 0 0.03" rpy="0 0 0"/>
      <geometry><box size="0.04 0.06 0.06"/></geometry>
    </visual>
    <collision name="jaw">
      <origin xyz="0 0 0.03" rpy="0 0 0"/>
      <geometry><box size="0.04 0.06 0.06"/></geometry>
    </collision>
  </link>
  <!-- the wrist camera: an optical frame (z along the tool axis, ROS convention) beside the forearm
       [est]; its intrinsics are in bluerov2-heavy-alpha5.toml -->
  <joint name="wrist_camera_joint" type="fixed">
    <parent link="arm_link4"/>
    <child link="wrist_camera_optical"/>
    <origin xyz="0.03 0 0.06" rpy="0 0 0"/>
  </joint>
  <link name="wrist_camera_optical"/>
  <!-- 8 x T200 [BR]: continuous joints whose axis is the direction of positive thrust; limits in the
       TOML file beside this one [T200] -->
  <joint name="thruster1" type="continuous">
    <parent link="base_link"/>
    <child link="thruster1_propeller"/>
    <origin xyz="0.14 -0.092 0" rpy="0 0 0"/>
    <axis xyz="-0.7071067812 -0.7071067812 0"/>
  </joint>
  <link name="thruster1_propeller"/>
  <joint name="thruster2" type="continuous">
    <parent link="base_link"/>
    <child link="thruster2_propeller"/>
    <origin xyz="0.14 0.092 0" rpy="0 0 0"/>
    <axis xyz="-0.7071067812 0.7071067812 0"/>
  </joint>
  <link name="thruster2_propeller"/>
  <joint name="thruster3" type="continuous">
    <parent link="base_link"/>
    <child link="thruster3_propeller"/>
    <origin xyz="-0.15 -0.092 0" rpy="0 0 0"/>
    <axis xyz="0.7071067812 -0.7071067812 0"/>
  </joint>
  <link name="thruster3_propeller"/>
  <joint name="thruster4" type="continuous">
    <parent link="base_link"/>
    <child link="thruster4_propeller"/>
    <origin xyz="-0.15 0.092 0" rpy="0 0 0"/>
    <axis xyz="0.7071067812 0.7071067812 0"/>
  </joint>
  <link name="thruster4_propeller"/>
  <joint name="thruster5" type="continuous">
    <parent link="base_link"/>
    <child link="thruster5_propeller"/>
    <origin xyz="0.118 -0.215 0.064" rpy="0 0 0"/>
    <axis xyz="0 0 -1"/>
  </joint>
  <link name="thruster5_propeller"/>
  <joint name="thruster6" type="continuous">
    <parent link="base_link"/>
    <child link="thruster6_propeller"/>
    <origin xyz="0.118 0.215 0.064" rpy="0 0 0"/>
    <axis xyz="0 0 -1"/>
  </joint>
  <link name="thruster6_propeller"/>
  <joint name="thruster7" type="continuous">
    <parent link="base_link"/>
    <child link="thruster7_propeller"/>
    <origin xyz="-0.118 -0.215 0.064" rpy="0 0 0"/>
    <axis xyz="0 0 -1"/>
  </joint>
  <link name="thruster7_propeller"/>
  <joint name="thruster8" type="continuous">
    <parent link="base_link"/>
    <child link="thruster8_propeller"/>
    <origin xyz="-0.118 0.215 0.064" rpy="0 0 0"/>
    <axis xyz="0 0 -1"/>
  </joint>
  <link name="thruster8_propeller"/>
  <gazebo>
    <plugin name="uuv_plugin" filename="libuuv_underwater_object_ros_plugin.so">
      <fluid_density>1000</fluid_density>
      <flow_velocity_topic>hydrodynamics/current_velocity</flow_velocity_topic>
      <!-- [vB]: V = 0.0134 m^3, r_B 1 cm above r_G; added mass 6.3567 7.1206 18.6863 0.1858 0.1348 0.2215; linear damping 13.7 0 33.0 0 0.8 0; quadratic 141 217 190 1.192 0.470 1.500 (written as Fossen derivatives) -->
      <link name="base_link">
        <neutrally_buoyant>0</neutrally_buoyant>
        <volume>0.0134</volume>
        <center_of_buoyancy>0 0 0.01</center_of_buoyancy>
        <hydrodynamic_model>
          <type>fossen</type>
          <added_mass>6.3567 0 0 0 0 0 0 7.1206 0 0 0 0 0 0 18.6863 0 0 0 0 0 0 0.1858 0 0 0 0 0 0 0.1348 0 0 0 0 0 0 0.2215</added_mass>
          <linear_damping>-13.7 -0 -33 -0 -0.8 -0</linear_damping>
          <quadratic_damping>-141 -217 -190 -1.192 -0.47 -1.5</quadratic_damping>
        </hydrodynamic_model>
      </link>
      <!-- arm_base: volume [A5], buoyancy at the centre of mass, added mass [est], no drag of its own (it sits in the vehicle's wake) -->
      <link name="arm_base">
        <neutrally_buoyant>0</neutrally_buoyant>
        <volume>0.000157</volume>
        <center_of_buoyancy>0 0 0</center_of_buoyancy>
        <hydrodynamic_model>
          <type>fossen</type>
          <added_mass>0.0157 0 0 0 0 0 0 0.157 0 0 0 -0.0082268 0 0 0.157 0 0.0082268 0 0 0 0 0 0 0 0 0 0.0082268 0 0.00057477909 0 0 -0.0082268 0 0 0 0.00057477909</added_mass>
          <linear_damping>-0 -0 -0 -0 -0 -0</linear_damping>
          <quadratic_damping>-0 -0 -0 -0 -0 -0</quadratic_damping>
        </hydrodynamic_model>
      </link>
      <!-- arm_link1: volume [A5], buoyancy at the centre of mass, added mass and drag [est] -->
      <link name="arm_link1">
        <neutrally_buoyant>0</neutrally_buoyant>
        <volume>3.2e-05</volume>
        <center_of_buoyancy>0 0 0</center_of_buoyancy>
        <hydrodynamic_model>
          <type>fossen</type>
          <added_mass>0.024263264 0 -0.012765615 0 -0.000528 0 0 0.032 0 0.000528 0 -0.00032 -0.012765615 0 0.010936736 0 0.00032 0 0 0.000528 0 1.1616e-05 0 -7.04e-06 -0.000528 0 0.00032 0 1.5882667e-05 0 0 -0.00032 0 -7.04e-06 0 4.2666667e-06</added_mass>
          <linear_damping>-0 -0 -0 -0 -0 -0</linear_damping>
          <quadratic_damping>-0.61575828 -0.68963042 -0.48851352 -7.2448876e-06 -9.9060033e-06 -2.6611157e-06</quadratic_damping>
        </hydrodynamic_model>
      </link>
      <!-- arm_link2: volume [A5], buoyancy at the centre of mass, added mass and drag [est] -->
      <link name="arm_link2">
        <neutrally_buoyant>0</neutrally_buoyant>
        <volume>0.000218</volume>
        <center_of_buoyancy>0 0 0</center_of_buoyancy>
        <hydrodynamic_model>
          <type>fossen</type>
          <added_mass>0.20417829 0 0.050207374 0 0.0158377 0 0 0.218 0 -0.0158377 0 -0.00436 0.050207374 0 0.035621713 0 0.00436 0 0 -0.0158377 0 0.0015341452 0 0.00042233867 0.0158377 0 0.00436 0 0.0016504119 0 0 -0.00436 0 0.00042233867 0 0.00011626667</added_mass>
          <linear_damping>-0 -0 -0 -0 -0 -0</linear_damping>
          <quadratic_damping>-3.3575728 -3.5572163 -0.92290931 -0.0028295023 -0.0030439389 -0.00021443655</quadratic_damping>
        </hydrodynamic_model>
      </link>
      <!-- arm_link3: volume [A5], buoyancy at the centre of mass, added mass and drag [est] -->
      <link name="arm_link3">
        <neutrally_buoyant>0</neutrally_buoyant>
        <volume>3.2e-05</volume>
        <center_of_buoyancy>0 0 0</center_of_buoyancy>
        <hydrodynamic_model>
          <type>fossen</type>
          <added_mass>0.024263264 0 0.012765615 0 -0.000528 0 0 0.032 0 0.000528 0 0.00032 0.012765615 0 0.010936736 0 -0.00032 0 0 0.000528 0 1.1616e-05 0 7.04e-06 -0.000528 0 -0.00032 0 1.5882667e-05 0 0 0.00032 0 7.04e-06 0 4.2666667e-06</added_mass>
          <linear_damping>-0 -0 -0 -0 -0 -0</linear_damping>
          <quadratic_damping>-0.61575828 -0.68963042 -0.48851352 -7.2448876e-06 -9.9060033e-06 -2.6611157e-06</quadratic_damping>
        </hydrodynamic_model>
      </link>
      <!-- arm_link4: volume [A5], buoyancy at the centre of mass, added mass and drag [est] -->
      <link name="arm_link4">
        <neutrally_buoyant>0</neutrally_buoyant>
        <volume>0.000134</volume>
        <center_of_buoyancy>0 0 0</center_of_buoyancy>
        <hydrodynamic_model>
          <type>fossen</type>
          <added_mass>0.134 0 0 0 -0.00668325 0 0 0.134 0 0.00668325 0 0 0 0 0.0134 0 0 0 0 0.00668325 0 0.00044443613 0 0 -0.00668325 0 0 0 0.00044443613 0 0 0 0 0 0 0</added_mass>
          <linear_damping>-0 -0 -0 -0 -0 -0</linear_damping>
          <quadratic_damping>-2.2689587 -2.2689587 -0.6716792 -0.00056299602 -0.00056299602 -0</quadratic_damping>
        </hydrodynamic_model>
      </link>
      <!-- jaw: 0.02 L, added mass rho V [est]; its drag is part of arm_link4's estimate -->
      <link name="jaw">
        <neutrally_buoyant>0</neutrally_buoyant>
        <volume>2e-05</volume>
        <center_of_buoyancy>0 0 0</center_of_buoyancy>
        <hydrodynamic_model>
          <type>fossen</type>
          <added_mass>0.02 0 0 0 0 0 0 0.02 0 0 0 0 0 0 0.02 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0</added_mass>
          <linear_damping>-0 -0 -0 -0 -0 -0</linear_damping>
          <quadratic_damping>-0 -0 -0 -0 -0 -0</quadratic_damping>
        </hydrodynamic_model>
      </link>
    </plugin>
  </gazebo>
  <gazebo>
    <plugin name="thruster1_thruster" filename="libuuv_thruster_ros_plugin.so">
      <linkName>thruster1_propeller</linkName>
      <jointName>thruster1</jointName>
      <dynamics><type>ZeroOrder</type></dynamics>
      <conversion><type>Basic</type><rotorConstant>1.0</rotorConstant></conversion>
    </plugin>
  </gazebo>
  <gazebo>
    <plugin name="thruster2_thruster" filename="libuuv_thruster_ros_plugin.so">
      <linkName>thruster2_propeller</linkName>
      <jointName>thruster2</jointName>
      <dynamics><type>ZeroOrder</type></dynamics>
      <conversion><type>Basic</type><rotorConstant>1.0</rotorConstant></conversion>
    </plugin>
  </gazebo>
  <gazebo>
    <plugin name="thruster3_thruster" filename="libuuv_thruster_ros_plugin.so">
      <linkName>thruster3_propeller</linkName>
      <jointName>thruster3</jointName>
      <dynamics><type>ZeroOrder</type></dynamics>
      <conversion><type>Basic</type><rotorConstant>1.0</rotorConstant></conversion>
    </plugin>
  </gazebo>
  <gazebo>
    <plugin name="thruster4_thruster" filename="libuuv_thruster_ros_plugin.so">
      <linkName>thruster4_propeller</linkName>
      <jointName>thruster4</jointName>
      <dynamics><type>ZeroOrder</type></dynamics>
      <conversion><type>Basic</type><rotorConstant>1.0</rotorConstant></conversion>
    </plugin>
  </gazebo>
  <gazebo>
    <plugin name="thruster5_thruster" filename="libuuv_thruster_ros_plugin.so">
      <linkName>thruster5_propeller</linkName>
      <jointName>thruster5</jointName>
      <dynamics><type>ZeroOrder</type></dynamics>
      <conversion><type>Basic</type><rotorConstant>1.0</rotorConstant></conversion>
    </plugin>
  </gazebo>
  <gazebo>
    <plugin name="thruster6_thruster" filename="libuuv_thruster_ros_plugin.so">
      <linkName>thruster6_propeller</linkName>
      <jointName>thruster6</jointName>
      <dynamics><type>ZeroOrder</type></dynamics>
      <conversion><type>Basic</type><rotorConstant>1.0</rotorConstant></conversion>
    </plugin>
  </gazebo>
  <gazebo>
    <plugin name="thruster7_thruster" filename="libuuv_thruster_ros_plugin.so">
      <linkName>thruster7_propeller</linkName>
      <jointName>thruster7</jointName>
      <dynamics><type>ZeroOrder</type></dynamics>
      <conversion><type>Basic</type><rotorConstant>1.0</rotorConstant></conversion>
    </plugin>
  </gazebo>
  <gazebo>
    <plugin name="thruster8_thruster" filename="libuuv_thruster_ros_plugin.so">
      <linkName>thruster8_propeller</linkName>
      <jointName>thruster8</jointName>
      <dynamics><type>ZeroOrder</type></dynamics>
      <conversion><type>Basic</type><rotorConstant>1.0</rotorConstant></conversion>
    </plugin>
  </gazebo>
</robot>
