# interseg_msgs: builds with colcon (ROS 2, rosidl) or catkin (ROS 1, genmsg) from the same msg/.
# msg/ holds the definitions interseg embeds in its recordings (a test keeps them identical to
# interseg_cli/msg). ROS 1 has no builtin_interfaces: its copy spells builtin_interfaces/Time as
# the primitive `time`, which is the same wire format and the definition interseg writes to .bag.
cmake_minimum_required(VERSION 3.8)
project(interseg_msgs)

set(MSG_FILES ActionEvent.msg ObjectContacts.msg PrimitiveRequest.msg PrimitiveResult.msg)

if("$ENV{ROS_VERSION}" STREQUAL "1")
  find_package(catkin REQUIRED COMPONENTS message_generation std_msgs geometry_msgs)
  set(ROS1_MSG_DIR "${CMAKE_CURRENT_BINARY_DIR}/msg_ros1")
  foreach(f ${MSG_FILES})
    file(READ "${CMAKE_CURRENT_SOURCE_DIR}/msg/${f}" text)
    string(REPLACE "builtin_interfaces/Time" "time" text "${text}")
    file(WRITE "${ROS1_MSG_DIR}/${f}" "${text}")
  endforeach()
  add_message_files(DIRECTORY "${ROS1_MSG_DIR}" FILES ${MSG_FILES})
  generate_messages(DEPENDENCIES std_msgs geometry_msgs)
  catkin_package(CATKIN_DEPENDS message_runtime std_msgs geometry_msgs)
else()
  find_package(ament_cmake REQUIRED)
  find_package(rosidl_default_generators REQUIRED)
  find_package(builtin_interfaces REQUIRED)
  find_package(std_msgs REQUIRED)
  find_package(geometry_msgs REQUIRED)
  set(ROS2_MSGS "")
  foreach(f ${MSG_FILES})
    list(APPEND ROS2_MSGS "msg/${f}")
  endforeach()
  rosidl_generate_interfaces(${PROJECT_NAME} ${ROS2_MSGS}
    DEPENDENCIES builtin_interfaces std_msgs geometry_msgs)
  ament_export_dependencies(rosidl_default_runtime)
  ament_package()
endif()
