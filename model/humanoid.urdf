<?xml version="1.0"?>
<!--
  The 17-link humanoid of "Effects of Dynamical Coupling on Biped-walking Behavior", Table 1,
  rooted at the supporting foot (here the right foot) as the paper's Fig. 1 numbers it.
  This file is the one source of the model: the plant loads it, Pinocchio loads it in the tests.

  Frames: x forward, y left, z up. In the zero configuration every link frame is aligned with
  the root frame and sits at the link's proximal joint. Pitch joints turn about -y, so a positive
  angle is counter-clockwise seen with the robot walking to the right; the support chain
  (joints 1-4) is measured from the foot upward, the free leg (joints 5-7) from the waist down.
  Joint i's viscous friction (dynamics damping, N m s/rad) is Table 1's d of link i.

  Table 1 gives lengths, masses and damping. Chosen here (not in the paper):
  - every link a uniform solid box, centre of mass at mid-length; the box sizes are the
    visual boxes below and the inertia tensors are m (b^2 + c^2) / 12 of those boxes;
  - foot 0.22 m long, heel 0.05 m behind the ankle, 0.10 m wide; "Foot 0.07 m" is the ankle height;
  - "Waist 0.27 m" is the hip-to-hip width; shoulders 0.20 m either side of the trunk axis;
  - joint limits (no knee hyperextension) and torque limits (effort, N m) for the plant.
  With these the vertical chain 0.07 + 0.40 + 0.38 + 0.10 + 0.10 + 0.41 + 0.24 = 1.70 m and the
  masses add up to 64.2 kg (both checked by a test).
-->
<robot name="vla_humanoid17">
  <!-- The floor. Massless: Pinocchio and our parser both treat it as the fixed root frame. -->
  <link name="ground"/>
  <!-- Link 1 (supporting foot). Box 0.22 x 0.10 x 0.07 m: heel 0.05 m behind the ankle, toe 0.17 m ahead, sole at z = 0. The collision box is the sole used for ground contact. -->
  <link name="r_foot">
    <inertial>
      <origin xyz="0.06 0 0.035" rpy="0 0 0"/>
      <mass value="1.3"/>
      <inertia ixx="0.001614166667" ixy="0" ixz="0" iyy="0.005774166667" iyz="0" izz="0.006326666667"/>
    </inertial>
    <visual>
      <origin xyz="0.06 0 0.035" rpy="0 0 0"/>
      <geometry><box size="0.22 0.1 0.07"/></geometry>
    </visual>
    <collision>
      <origin xyz="0.06 0 0.035" rpy="0 0 0"/>
      <geometry><box size="0.22 0.1 0.07"/></geometry>
    </collision>
  </link>
  <!-- Link 2 -->
  <link name="r_lower_leg">
    <inertial>
      <origin xyz="0 0 0.2" rpy="0 0 0"/>
      <mass value="3.4"/>
      <inertia ixx="0.04816666667" ixy="0" ixz="0" iyy="0.04816666667" iyz="0" izz="0.005666666667"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.2" rpy="0 0 0"/>
      <geometry><box size="0.1 0.1 0.4"/></geometry>
    </visual>
  </link>
  <!-- Link 3 -->
  <link name="r_upper_leg">
    <inertial>
      <origin xyz="0 0 0.19" rpy="0 0 0"/>
      <mass value="7.3"/>
      <inertia ixx="0.09976666667" ixy="0" ixz="0" iyy="0.09976666667" iyz="0" izz="0.02384666667"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.19" rpy="0 0 0"/>
      <geometry><box size="0.14 0.14 0.38"/></geometry>
    </visual>
  </link>
  <!-- Link 4: a bar from the support hip (its frame origin) to the free hip, 0.27 m along y (Table 1 'Waist 0.27' read as hip-to-hip width). -->
  <link name="waist">
    <inertial>
      <origin xyz="0 0.135 0" rpy="0 0 0"/>
      <mass value="2"/>
      <inertia ixx="0.01381666667" ixy="0" ixz="0" iyy="0.005416666667" iyz="0" izz="0.0159"/>
    </inertial>
    <visual>
      <origin xyz="0 0.135 0" rpy="0 0 0"/>
      <geometry><box size="0.15 0.27 0.1"/></geometry>
    </visual>
  </link>
  <!-- Link 5 (free leg hangs from the waist) -->
  <link name="l_upper_leg">
    <inertial>
      <origin xyz="0 0 -0.19" rpy="0 0 0"/>
      <mass value="7.3"/>
      <inertia ixx="0.09976666667" ixy="0" ixz="0" iyy="0.09976666667" iyz="0" izz="0.02384666667"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.19" rpy="0 0 0"/>
      <geometry><box size="0.14 0.14 0.38"/></geometry>
    </visual>
  </link>
  <!-- Link 6 -->
  <link name="l_lower_leg">
    <inertial>
      <origin xyz="0 0 -0.2" rpy="0 0 0"/>
      <mass value="3.4"/>
      <inertia ixx="0.04816666667" ixy="0" ixz="0" iyy="0.04816666667" iyz="0" izz="0.005666666667"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.2" rpy="0 0 0"/>
      <geometry><box size="0.1 0.1 0.4"/></geometry>
    </visual>
  </link>
  <!-- Link 7 (free foot): same box as link 1, frame at the ankle. -->
  <link name="l_foot">
    <inertial>
      <origin xyz="0.06 0 -0.035" rpy="0 0 0"/>
      <mass value="1.3"/>
      <inertia ixx="0.001614166667" ixy="0" ixz="0" iyy="0.005774166667" iyz="0" izz="0.006326666667"/>
    </inertial>
    <visual>
      <origin xyz="0.06 0 -0.035" rpy="0 0 0"/>
      <geometry><box size="0.22 0.1 0.07"/></geometry>
    </visual>
    <collision>
      <origin xyz="0.06 0 -0.035" rpy="0 0 0"/>
      <geometry><box size="0.22 0.1 0.07"/></geometry>
    </collision>
  </link>
  <!-- Link 8 -->
  <link name="lower_body">
    <inertial>
      <origin xyz="0 0 0.05" rpy="0 0 0"/>
      <mass value="2"/>
      <inertia ixx="0.01473333333" ixy="0" ixz="0" iyy="0.007066666667" iyz="0" izz="0.01846666667"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.05" rpy="0 0 0"/>
      <geometry><box size="0.18 0.28 0.1"/></geometry>
    </visual>
  </link>
  <!-- Link 9 -->
  <link name="middle_body">
    <inertial>
      <origin xyz="0 0 0.05" rpy="0 0 0"/>
      <mass value="2"/>
      <inertia ixx="0.01666666667" ixy="0" ixz="0" iyy="0.007066666667" iyz="0" izz="0.0204"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.05" rpy="0 0 0"/>
      <geometry><box size="0.18 0.3 0.1"/></geometry>
    </visual>
  </link>
  <!-- Link 10: shoulders at its top corners, 0.20 m either side (chosen), neck at its top centre. -->
  <link name="upper_body">
    <inertial>
      <origin xyz="0 0 0.205" rpy="0 0 0"/>
      <mass value="21.5"/>
      <inertia ixx="0.5333791667" ixy="0" ixz="0" iyy="0.3728458333" iyz="0" izz="0.3038666667"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.205" rpy="0 0 0"/>
      <geometry><box size="0.2 0.36 0.41"/></geometry>
    </visual>
  </link>
  <!-- Link 11 -->
  <link name="r_upper_arm">
    <inertial>
      <origin xyz="0 0 -0.155" rpy="0 0 0"/>
      <mass value="2.3"/>
      <inertia ixx="0.01964583333" ixy="0" ixz="0" iyy="0.01964583333" iyz="0" izz="0.002453333333"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.155" rpy="0 0 0"/>
      <geometry><box size="0.08 0.08 0.31"/></geometry>
    </visual>
  </link>
  <!-- Link 12 -->
  <link name="r_lower_arm">
    <inertial>
      <origin xyz="0 0 -0.12" rpy="0 0 0"/>
      <mass value="1.4"/>
      <inertia ixx="0.007291666667" ixy="0" ixz="0" iyy="0.007291666667" iyz="0" izz="0.001143333333"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.12" rpy="0 0 0"/>
      <geometry><box size="0.07 0.07 0.24"/></geometry>
    </visual>
  </link>
  <!-- Link 13 -->
  <link name="r_hand">
    <inertial>
      <origin xyz="0 0 -0.09" rpy="0 0 0"/>
      <mass value="0.4"/>
      <inertia ixx="0.00111" ixy="0" ixz="0" iyy="0.001293333333" iyz="0" izz="0.0002433333333"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.09" rpy="0 0 0"/>
      <geometry><box size="0.08 0.03 0.18"/></geometry>
    </visual>
  </link>
  <!-- Link 14 -->
  <link name="l_upper_arm">
    <inertial>
      <origin xyz="0 0 -0.155" rpy="0 0 0"/>
      <mass value="2.3"/>
      <inertia ixx="0.01964583333" ixy="0" ixz="0" iyy="0.01964583333" iyz="0" izz="0.002453333333"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.155" rpy="0 0 0"/>
      <geometry><box size="0.08 0.08 0.31"/></geometry>
    </visual>
  </link>
  <!-- Link 15 -->
  <link name="l_lower_arm">
    <inertial>
      <origin xyz="0 0 -0.12" rpy="0 0 0"/>
      <mass value="1.4"/>
      <inertia ixx="0.007291666667" ixy="0" ixz="0" iyy="0.007291666667" iyz="0" izz="0.001143333333"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.12" rpy="0 0 0"/>
      <geometry><box size="0.07 0.07 0.24"/></geometry>
    </visual>
  </link>
  <!-- Link 16 -->
  <link name="l_hand">
    <inertial>
      <origin xyz="0 0 -0.09" rpy="0 0 0"/>
      <mass value="0.4"/>
      <inertia ixx="0.00111" ixy="0" ixz="0" iyy="0.001293333333" iyz="0" izz="0.0002433333333"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.09" rpy="0 0 0"/>
      <geometry><box size="0.08 0.03 0.18"/></geometry>
    </visual>
  </link>
  <!-- Link 17 -->
  <link name="head">
    <inertial>
      <origin xyz="0 0 0.12" rpy="0 0 0"/>
      <mass value="4.5"/>
      <inertia ixx="0.0312" ixy="0" ixz="0" iyy="0.03375" iyz="0" izz="0.02175"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.12" rpy="0 0 0"/>
      <geometry><box size="0.18 0.16 0.24"/></geometry>
    </visual>
  </link>
  <link name="head_point"/>
  <link name="l_sole"/>
  <!-- Joint 1: the supporting foot's pitch about its ground contact (unactuated, effort 0). Its origin, the sole point under the ankle, is the URDF root frame's (0, -0.135, 0): the body's mid-plane is y = 0. -->
  <joint name="joint1" type="revolute">
    <parent link="ground"/>
    <child link="r_foot"/>
    <origin xyz="0 -0.135 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-1.2" upper="1.2" effort="0" velocity="30"/>
    <dynamics damping="10" friction="0"/>
  </joint>
  <!-- Joint 2: support ankle. q2 < 0 dorsiflexes (shin leans forward). -->
  <joint name="joint2" type="revolute">
    <parent link="r_foot"/>
    <child link="r_lower_leg"/>
    <origin xyz="0 0 0.07" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-0.8" upper="0.9" effort="200" velocity="30"/>
    <dynamics damping="10" friction="0"/>
  </joint>
  <!-- Joint 3: support knee. q3 > 0 flexes; q3 < 0 would hyperextend and is outside the limit. -->
  <joint name="joint3" type="revolute">
    <parent link="r_lower_leg"/>
    <child link="r_upper_leg"/>
    <origin xyz="0 0 0.4" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="0" upper="2.4" effort="300" velocity="30"/>
    <dynamics damping="10" friction="0"/>
  </joint>
  <!-- Joint 4: support hip (waist relative to the support thigh). q4 < 0 is hip flexion. -->
  <joint name="joint4" type="revolute">
    <parent link="r_upper_leg"/>
    <child link="waist"/>
    <origin xyz="0 0 0.38" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-2" upper="0.8" effort="300" velocity="30"/>
    <dynamics damping="10" friction="0"/>
  </joint>
  <!-- Joint 5: free hip. q5 > 0 swings the free thigh forward (flexion). -->
  <joint name="joint5" type="revolute">
    <parent link="waist"/>
    <child link="l_upper_leg"/>
    <origin xyz="0 0.27 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-0.8" upper="2" effort="300" velocity="30"/>
    <dynamics damping="10" friction="0"/>
  </joint>
  <!-- Joint 6: free knee. q6 < 0 flexes. -->
  <joint name="joint6" type="revolute">
    <parent link="l_upper_leg"/>
    <child link="l_lower_leg"/>
    <origin xyz="0 0 -0.38" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-2.4" upper="0" effort="300" velocity="30"/>
    <dynamics damping="10" friction="0"/>
  </joint>
  <!-- Joint 7: free ankle. q7 > 0 lifts the toes (dorsiflexion). -->
  <joint name="joint7" type="revolute">
    <parent link="l_lower_leg"/>
    <child link="l_foot"/>
    <origin xyz="0 0 -0.4" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-0.9" upper="0.8" effort="200" velocity="30"/>
    <dynamics damping="10" friction="0"/>
  </joint>
  <!-- Joint 8: trunk twist about the trunk's long axis (+z, counter-clockwise seen from above). The paper calls it waist 'roll'. -->
  <joint name="joint8" type="revolute">
    <parent link="waist"/>
    <child link="lower_body"/>
    <origin xyz="0 0.135 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.2" upper="1.2" effort="200" velocity="30"/>
    <dynamics damping="10" friction="0"/>
  </joint>
  <!-- Joint 9: lateral bend (roll about +x; q9 > 0 tilts the trunk toward the right (-y)). -->
  <joint name="joint9" type="revolute">
    <parent link="lower_body"/>
    <child link="middle_body"/>
    <origin xyz="0 0 0.1" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.6" upper="0.6" effort="200" velocity="30"/>
    <dynamics damping="10" friction="0"/>
  </joint>
  <!-- Joint 10: trunk pitch. q10 > 0 leans back (counter-clockwise about -y), q10 < 0 bends forward. -->
  <joint name="joint10" type="revolute">
    <parent link="middle_body"/>
    <child link="upper_body"/>
    <origin xyz="0 0 0.1" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-1" upper="0.6" effort="300" velocity="30"/>
    <dynamics damping="10" friction="0"/>
  </joint>
  <!-- Joint 11: right shoulder pitch. q11 > 0 swings the arm forward. -->
  <joint name="joint11" type="revolute">
    <parent link="upper_body"/>
    <child link="r_upper_arm"/>
    <origin xyz="0 -0.2 0.41" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-3" upper="3" effort="100" velocity="30"/>
    <dynamics damping="0.03" friction="0"/>
  </joint>
  <!-- Joint 12: right elbow. q12 > 0 flexes (forearm forward). -->
  <joint name="joint12" type="revolute">
    <parent link="r_upper_arm"/>
    <child link="r_lower_arm"/>
    <origin xyz="0 0 -0.31" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="0" upper="2.6" effort="50" velocity="30"/>
    <dynamics damping="1" friction="0"/>
  </joint>
  <!-- Joint 13: right wrist. -->
  <joint name="joint13" type="revolute">
    <parent link="r_lower_arm"/>
    <child link="r_hand"/>
    <origin xyz="0 0 -0.24" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-1.2" upper="1.2" effort="20" velocity="30"/>
    <dynamics damping="2" friction="0"/>
  </joint>
  <!-- Joint 14: left shoulder pitch. -->
  <joint name="joint14" type="revolute">
    <parent link="upper_body"/>
    <child link="l_upper_arm"/>
    <origin xyz="0 0.2 0.41" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-3" upper="3" effort="100" velocity="30"/>
    <dynamics damping="0.03" friction="0"/>
  </joint>
  <!-- Joint 15: left elbow. -->
  <joint name="joint15" type="revolute">
    <parent link="l_upper_arm"/>
    <child link="l_lower_arm"/>
    <origin xyz="0 0 -0.31" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="0" upper="2.6" effort="50" velocity="30"/>
    <dynamics damping="1" friction="0"/>
  </joint>
  <!-- Joint 16: left wrist. -->
  <joint name="joint16" type="revolute">
    <parent link="l_lower_arm"/>
    <child link="l_hand"/>
    <origin xyz="0 0 -0.24" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-1.2" upper="1.2" effort="20" velocity="30"/>
    <dynamics damping="2" friction="0"/>
  </joint>
  <!-- Joint 17: neck pitch. -->
  <joint name="joint17" type="revolute">
    <parent link="upper_body"/>
    <child link="head"/>
    <origin xyz="0 0 0.41" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-0.8" upper="0.8" effort="50" velocity="30"/>
    <dynamics damping="0.5" friction="0"/>
  </joint>
  <!-- The head reference point: the head's centre. psi(t), J_h and the head position of Eq. (7) refer to it. -->
  <joint name="head_point_joint" type="fixed">
    <parent link="head"/>
    <child link="head_point"/>
    <origin xyz="0 0 0.12" rpy="0 0 0"/>
  </joint>
  <!-- The sole point under the free ankle: where joint 1 sits when this foot becomes the supporting foot (re-rooting). -->
  <joint name="l_sole_joint" type="fixed">
    <parent link="l_foot"/>
    <child link="l_sole"/>
    <origin xyz="0 0 -0.07" rpy="0 0 0"/>
  </joint>
</robot>
