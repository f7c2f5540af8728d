# tf2_msgs/TFMessage only (geometry2's tf2_msgs also has TF2Error, FrameGraph and
# LookupTransform, which lgr2 does not use). The message text is upstream's, so the type hash
# (RIHS01) matches and rviz2, tf2_echo and Foxglove read our /tf and /tf_static.
cmake_minimum_required(VERSION 3.16)
project(tf2_msgs)

find_package(ament_cmake REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(geometry_msgs REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(Python3 REQUIRED COMPONENTS Interpreter Development.Module NumPy)

# The PyPI wheels export their <pkg>__rosidl_generator_py targets with the include folders of
# the interpreter they were built with (/opt/python/... of the wheel builder), which CMake
# refuses to link against. Keep the folders that exist and add this interpreter's and NumPy's.
foreach(_dep builtin_interfaces std_msgs geometry_msgs)
  set(_target "${_dep}::${_dep}__rosidl_generator_py")
  if(TARGET ${_target})
    get_target_property(_dirs ${_target} INTERFACE_INCLUDE_DIRECTORIES)
    set(_kept ${Python3_INCLUDE_DIRS} ${Python3_NumPy_INCLUDE_DIRS})
    foreach(_dir IN LISTS _dirs)
      if(EXISTS "${_dir}")
        list(APPEND _kept "${_dir}")
      endif()
    endforeach()
    list(REMOVE_DUPLICATES _kept)
    set_target_properties(${_target} PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${_kept}")
  endif()
endforeach()

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/TFMessage.msg"
  DEPENDENCIES builtin_interfaces geometry_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
