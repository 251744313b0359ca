cmake_minimum_required(VERSION 3.16)
project(msg_defs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)
find_package(geometry_msgs REQUIRED)


file(GLOB msg_files RELATIVE ${CMAKE_CURRENT_SOURCE_DIR} msg/*.msg)
file(GLOB srv_files RELATIVE ${CMAKE_CURRENT_SOURCE_DIR} srv/*.srv)
list(SORT msg_files)
list(SORT srv_files)

rosidl_generate_interfaces(${PROJECT_NAME}
  ${msg_files}
  ${srv_files}
  DEPENDENCIES std_msgs geometry_msgs
)

# The PyPI ROS wheels export <dep>::<dep>__rosidl_generator_py targets whose
# include path names a directory of the machine that built the wheels
# (/opt/python/cp311-cp311/...). CMake's generate step fails on the missing
# path, so point those targets at this interpreter's headers instead. This
# runs after rosidl_generate_interfaces, which finds service_msgs itself.
find_package(Python3 REQUIRED COMPONENTS Interpreter Development NumPy)
foreach(dep std_msgs geometry_msgs builtin_interfaces service_msgs)
  if(TARGET ${dep}::${dep}__rosidl_generator_py)
    set_target_properties(${dep}::${dep}__rosidl_generator_py PROPERTIES
      INTERFACE_INCLUDE_DIRECTORIES "${Python3_INCLUDE_DIRS};${Python3_NumPy_INCLUDE_DIRS}")
  endif()
endforeach()

ament_export_dependencies(rosidl_default_runtime)
ament_package()
