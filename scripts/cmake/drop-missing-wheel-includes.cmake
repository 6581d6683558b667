# Passed to every CMake package as CMAKE_PROJECT_INCLUDE (see scripts/setup).
#
# The ROS 2 wheels from PyPI export imported targets whose INTERFACE_INCLUDE_DIRECTORIES name
# include directories of the machine that built them (/opt/python/cp311-cp311/...). CMake refuses
# to generate with a non-existent include path, so once the whole top directory has been read
# (all find_package calls done) we drop those entries from every imported target. The wheel
# files are left untouched; our own targets find Python and NumPy headers themselves.
cmake_minimum_required(VERSION 3.21)

function(_tol_drop_missing_wheel_includes)
  get_property(_targets DIRECTORY "${CMAKE_SOURCE_DIR}" PROPERTY IMPORTED_TARGETS)
  foreach(_target IN LISTS _targets)
    get_target_property(_dirs ${_target} INTERFACE_INCLUDE_DIRECTORIES)
    if(NOT _dirs)
      continue()
    endif()
    set(_kept "")
    foreach(_dir IN LISTS _dirs)
      if(_dir MATCHES "^/opt/python/" AND NOT EXISTS "${_dir}")
        continue()
      endif()
      list(APPEND _kept "${_dir}")
    endforeach()
    set_target_properties(${_target} PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${_kept}")
  endforeach()
endfunction()

cmake_language(DEFER DIRECTORY "${CMAKE_SOURCE_DIR}" CALL _tol_drop_missing_wheel_includes)
