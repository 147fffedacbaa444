<?xml version="1.0"?>
<package format="3">
  <name>revtool_msgs</name>
  <version>0.1.0</version>
  <description>Messages of revtool runs (ActionStep).</description>
  <maintainer email="revtool@users.noreply.github.com">the revtool developers</maintainer>
  <license>BSD-3-Clause</license>
  <url type="repository">https://github.com/revtool/revtool</url>
  <url type="bugtracker">https://github.com/revtool/revtool/issues</url>
  <buildtool_depend>ament_cmake</buildtool_depend>
  <buildtool_depend>rosidl_default_generators</buildtool_depend>
  <depend>std_msgs</depend>
  <depend>builtin_interfaces</depend>
  <exec_depend>rosidl_default_runtime</exec_depend>
  <member_of_group>rosidl_interface_packages</member_of_group>
  <export><build_type>ament_cmake</build_type></export>
</package>
