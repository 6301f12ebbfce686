# Work-around for a defect of the ROS 2 Jazzy PyPI wheels: the exported targets
# <pkg>::<pkg>__rosidl_generator_py carry the wheel builder's absolute include
# paths (/opt/python/cp311-cp311/include/python3.11 and its numpy include dir),
# which do not exist here, so CMake's generate step fails. Passed with
# -DCMAKE_PROJECT_INCLUDE=<this file>; at the end of configure it rewrites every
# non-existent include dir of the imported targets to this interpreter's own
# Python and numpy include dirs. A no-op on a regular ROS install.

function(bruce_fix_wheel_include_dirs)
  find_package(Python3 REQUIRED COMPONENTS Interpreter Development NumPy)
  get_property(_targets DIRECTORY "${CMAKE_SOURCE_DIR}" PROPERTY IMPORTED_TARGETS)
  foreach(_t IN LISTS _targets)
    get_target_property(_dirs ${_t} INTERFACE_INCLUDE_DIRECTORIES)
    if(NOT _dirs)
      continue()
    endif()
    set(_new "")
    set(_changed FALSE)
    foreach(_d IN LISTS _dirs)
      if(_d MATCHES "^/opt/python/" AND NOT EXISTS "${_d}")
        set(_changed TRUE)
        if(_d MATCHES "numpy")
          list(APPEND _new "${Python3_NumPy_INCLUDE_DIRS}")
        else()
          list(APPEND _new "${Python3_INCLUDE_DIRS}")
        endif()
      else()
        list(APPEND _new "${_d}")
      endif()
    endforeach()
    if(_changed)
      list(REMOVE_DUPLICATES _new)
      set_target_properties(${_t} PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${_new}")
    endif()
  endforeach()
endfunction()

cmake_language(DEFER DIRECTORY "${CMAKE_SOURCE_DIR}" CALL bruce_fix_wheel_include_dirs)
