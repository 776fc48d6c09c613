<robot name="tiny">
  <link name="base_link"></link>
  <link name="rocker_l"/>
  <link name="bogie_l"/>
  <link name="wheel_lf"><visual><geometry><cylinder radius="0.1" length="0.08"/></geometry></visual></link>
  <link name="wheel_lm"><visual><geometry><cylinder radius="0.1" length="0.08"/></geometry></visual></link>
  <link name="wheel_lr"><visual><geometry><cylinder radius="0.1" length="0.08"/></geometry></visual></link>
  <joint name="rocker_l_joint" type="revolute"><parent link="base_link"/><child link="rocker_l"/><origin xyz="0.05 0.3 0.2"/><axis xyz="0 1 0"/><limit lower="-0.4" upper="0.4" effort="1" velocity="1"/></joint>
  <joint name="bogie_l_joint" type="revolute"><parent link="rocker_l"/><child link="bogie_l"/><origin xyz="-0.25 0 -0.1"/><axis xyz="0 1 0"/><limit lower="-0.6" upper="0.6" effort="1" velocity="1"/></joint>
  <joint name="wheel_lf_joint" type="continuous"><parent link="rocker_l"/><child link="wheel_lf"/><origin xyz="0.35 0 -0.2"/><axis xyz="0 1 0"/></joint>
  <joint name="wheel_lm_joint" type="continuous"><parent link="bogie_l"/><child link="wheel_lm"/><origin xyz="0.2 0 -0.1"/><axis xyz="0 1 0"/></joint>
  <joint name="wheel_lr_joint" type="continuous"><parent link="bogie_l"/><child link="wheel_lr"/><origin xyz="-0.2 0 -0.1"/><axis xyz="0 1 0"/></joint>
  <link name="rocker_r"/>
  <link name="bogie_r"/>
  <link name="wheel_rf"><visual><geometry><cylinder radius="0.1" length="0.08"/></geometry></visual></link>
  <link name="wheel_rm"><visual><geometry><cylinder radius="0.1" length="0.08"/></geometry></visual></link>
  <link name="wheel_rr"><visual><geometry><cylinder radius="0.1" length="0.08"/></geometry></visual></link>
  <joint name="rocker_r_joint" type="revolute"><parent link="base_link"/><child link="rocker_r"/><origin xyz="0.05 -0.3 0.2"/><axis xyz="0 1 0"/><limit lower="-0.4" upper="0.4" effort="1" velocity="1"/></joint>
  <joint name="bogie_r_joint" type="revolute"><parent link="rocker_r"/><child link="bogie_r"/><origin xyz="-0.25 0 -0.1"/><axis xyz="0 1 0"/><limit lower="-0.6" upper="0.6" effort="1" velocity="1"/></joint>
  <joint name="wheel_rf_joint" type="continuous"><parent link="rocker_r"/><child link="wheel_rf"/><origin xyz="0.35 0 -0.2"/><axis xyz="0 1 0"/></joint>
  <joint name="wheel_rm_joint" type="continuous"><parent link="bogie_r"/><child link="wheel_rm"/><origin xyz="0.2 0 -0.1"/><axis xyz="0 1 0"/></joint>
  <joint name="wheel_rr_joint" type="continuous"><parent link="bogie_r"/><child link="wheel_rr"/><origin xyz="-0.2 0 -0.1"/><axis xyz="0 1 0"/></joint>
</robot>
