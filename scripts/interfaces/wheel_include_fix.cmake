# Included at the end of each CMakeLists.txt under scripts/interfaces/ (scripts/build_msgs.sh).
#
# The ros-jazzy-* wheels were built in a manylinux container, and their exported
# <pkg>__rosidl_generator_py targets name that container's Python and NumPy include
# directories (/opt/python/cpXY-cpXY/...). They do not exist here, and CMake refuses to
# generate a target that links them. The generated extension adds this interpreter's own
# Python and NumPy include directories itself, so the non-existent entries are dropped
# (from the imported targets in this build only; the wheels' files are not touched).
get_directory_property(_imported IMPORTED_TARGETS)
foreach(_t IN LISTS _imported)
  get_target_property(_dirs ${_t} INTERFACE_INCLUDE_DIRECTORIES)
  if(NOT _dirs)
    continue()
  endif()
  set(_kept "")
  set(_dropped "")
  foreach(_d IN LISTS _dirs)
    if(_d MATCHES "^\\$<" OR EXISTS "${_d}")
      list(APPEND _kept "${_d}")
    else()
      list(APPEND _dropped "${_d}")
    endif()
  endforeach()
  if(_dropped)
    message(STATUS "${PROJECT_NAME}: dropping non-existent include dirs of ${_t}: ${_dropped}")
    set_target_properties(${_t} PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${_kept}")
  endif()
endforeach()
