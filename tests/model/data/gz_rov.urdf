<?xml version="1.0"?>
<!-- A small ROV with a one-joint arm in gz-sim's dialect, written by hand for the import tests: one
     Hydrodynamics system per link with signed Fossen derivatives in the link frame (FLU), buoyancy from the
     collision volume (gz-sim's Buoyancy system), SDF's fluid_added_mass on the arm, gz-sim Thruster systems. -->
<robot name="gz_rov">
  <link name="base_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="15.0"/>
      <inertia ixx="0.5" ixy="0" ixz="0" iyy="0.6" iyz="0" izz="0.7"/>
    </inertial>
    <collision name="hull">
      <origin xyz="0 0 0.05" rpy="0 0 0"/>
      <geometry><box size="0.3 0.25 0.2"/></geometry>
    </collision>
  </link>
  <link name="arm_link">
    <inertial>
      <origin xyz="0 0 -0.1" rpy="0 0 0"/>
      <mass value="1.5"/>
      <inertia ixx="0.004" ixy="0" ixz="0" iyy="0.004" iyz="0" izz="0.002"/>
      <fluid_added_mass>
        <xx>0.3</xx><xz>0.02</xz><yy>0.9</yy><yr>0.05</yr><zz>0.9</zz>
        <pp>0.001</pp><qq>0.004</qq><rr>0.004</rr>
      </fluid_added_mass>
    </inertial>
    <collision name="arm_ball">
      <origin xyz="0 0 -0.1" rpy="0 0 0"/>
      <geometry><sphere radius="0.05"/></geometry>
    </collision>
  </link>
  <link name="propeller_a"/>
  <link name="propeller_b"/>
  <joint name="elbow" type="revolute">
    <parent link="base_link"/>
    <child link="arm_link"/>
    <origin xyz="0.2 0.1 -0.1" rpy="0.3 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.5" upper="0.5" effort="10" velocity="1"/>
  </joint>
  <joint name="thruster_a" type="continuous">
    <parent link="base_link"/>
    <child link="propeller_a"/>
    <origin xyz="-0.15 0.1 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
  </joint>
  <joint name="thruster_b" type="continuous">
    <parent link="base_link"/>
    <child link="propeller_b"/>
    <origin xyz="0 -0.1 0.05" rpy="0 -1.5707963267948966 0"/>
    <axis xyz="1 0 0"/>
  </joint>
  <gazebo>
    <plugin filename="gz-sim-hydrodynamics-system" name="gz::sim::systems::Hydrodynamics">
      <link_name>base_link</link_name>
      <water_density>1000</water_density>
      <xDotU>-5</xDotU><yDotV>-6</yDotV><zDotW>-7</zDotW><kDotP>-0.1</kDotP><mDotQ>-0.2</mDotQ><nDotR>-0.3</nDotR>
      <xDotW>-0.2</xDotW><zDotU>-0.2</zDotU><yDotR>-0.4</yDotR><nDotV>-0.4</nDotV>
      <xU>-10</xU><yV>-11</yV><zW>-12</zW><kP>-1</kP><mQ>-2</mQ><nR>-3</nR><xW>-0.5</xW>
      <xUabsU>-50</xUabsU><yVabsV>-60</yVabsV><zWW>-70</zWW><kPabsP>-4</kPabsP><mQabsQ>-5</mQabsQ>
      <nRabsR>-6</nRabsR>
    </plugin>
  </gazebo>
  <gazebo>
    <plugin filename="gz-sim-thruster-system" name="gz::sim::systems::Thruster">
      <joint_name>thruster_a</joint_name>
      <thrust_coefficient>0.004</thrust_coefficient>
      <fluid_density>1000</fluid_density>
      <propeller_diameter>0.1</propeller_diameter>
      <max_thrust_cmd>40</max_thrust_cmd>
      <min_thrust_cmd>-25</min_thrust_cmd>
    </plugin>
  </gazebo>
  <gazebo>
    <plugin filename="gz-sim-thruster-system" name="gz::sim::systems::Thruster">
      <joint_name>thruster_b</joint_name>
      <max_thrust_cmd>20</max_thrust_cmd>
      <min_thrust_cmd>-20</min_thrust_cmd>
    </plugin>
  </gazebo>
</robot>
