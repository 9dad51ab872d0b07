# tandem_lcm_types(<target> <dir>)
# Generates C++ headers for every <dir>/*.lcm into the build tree (an INTERFACE library
# <target>, also tandem::lcmtypes), Python modules (lcm-gen -p: the package `tandem`, plain
# `struct` code that needs no lcm module) into lcmtypes/python, and, when Java is available,
# <target>.jar for lcm-spy. Nothing is written into the source tree. cmake/Install.cmake
# installs all three.
find_program(LCM_GEN lcm-gen REQUIRED)

function(tandem_lcm_types target dir)
  file(GLOB lcm_files CONFIGURE_DEPENDS ${dir}/*.lcm)
  set(cpp_out ${CMAKE_BINARY_DIR}/lcmtypes/cpp)
  set(py_out ${CMAKE_BINARY_DIR}/lcmtypes/python)
  set(headers)
  set(py_modules ${py_out}/tandem/__init__.py)
  foreach(f ${lcm_files})
    get_filename_component(name ${f} NAME_WE)
    list(APPEND headers ${cpp_out}/tandem/${name}.hpp)
    list(APPEND py_modules ${py_out}/tandem/${name}.py)
  endforeach()
  add_custom_command(
    OUTPUT ${headers}
    COMMAND ${CMAKE_COMMAND} -E make_directory ${cpp_out}
    COMMAND ${LCM_GEN} --cpp --cpp-std=c++11 --cpp-hpath ${cpp_out} ${lcm_files}
    DEPENDS ${lcm_files}
    COMMENT "lcm-gen C++ headers for ${target}")
  add_custom_command(
    OUTPUT ${py_modules}
    COMMAND ${CMAKE_COMMAND} -E remove_directory ${py_out}
    COMMAND ${CMAKE_COMMAND} -E make_directory ${py_out}
    COMMAND ${LCM_GEN} --python --ppath ${py_out} ${lcm_files}
    DEPENDS ${lcm_files}
    COMMENT "lcm-gen Python types for ${target}")
  add_custom_target(${target}_gen ALL DEPENDS ${headers} ${py_modules})
  set_property(GLOBAL PROPERTY TANDEM_LCM_CPP_DIR ${cpp_out})
  set_property(GLOBAL PROPERTY TANDEM_LCM_PYTHON_DIR ${py_out})
  add_library(${target} INTERFACE)
  add_library(tandem::lcmtypes ALIAS ${target})
  set_target_properties(${target} PROPERTIES EXPORT_NAME lcmtypes)
  add_dependencies(${target} ${target}_gen)
  target_include_directories(${target} SYSTEM INTERFACE $<BUILD_INTERFACE:${cpp_out}>)
  # installed: an imported target's include folders are system ones anyway
  target_include_directories(${target} INTERFACE $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
  target_link_libraries(${target} INTERFACE PkgConfig::LCM)
  # LCM 1.3.1's coretypes decode doubles through int64_t pointers: every user of the types needs
  # this (the project sets it globally; a project that finds the installed package gets it here)
  target_compile_options(${target} INTERFACE -fno-strict-aliasing)

  if(TANDEM_BUILD_JAVA)
    find_package(Java COMPONENTS Development)
    find_file(LCM_JAR lcm.jar PATHS /usr/share/java /usr/local/share/java)
    if(Java_JAVAC_EXECUTABLE AND Java_JAR_EXECUTABLE AND LCM_JAR)
      set(java_out ${CMAKE_BINARY_DIR}/lcmtypes/java)
      set(jar ${CMAKE_BINARY_DIR}/lcmtypes/${target}.jar)
      set(java_sources)
      foreach(f ${lcm_files})
        get_filename_component(name ${f} NAME_WE)
        list(APPEND java_sources ${java_out}/src/tandem/${name}.java)
      endforeach()
      add_custom_command(
        OUTPUT ${jar}
        COMMAND ${CMAKE_COMMAND} -E remove_directory ${java_out}
        COMMAND ${CMAKE_COMMAND} -E make_directory ${java_out}/classes
        COMMAND ${LCM_GEN} --java --jpath ${java_out}/src ${lcm_files}
        COMMAND ${Java_JAVAC_EXECUTABLE} -nowarn --release 8 -cp ${LCM_JAR} -d ${java_out}/classes ${java_sources}
        COMMAND ${Java_JAR_EXECUTABLE} cf ${jar} -C ${java_out}/classes .
        DEPENDS ${lcm_files}
        COMMENT "lcm-gen Java types and ${target}.jar for lcm-spy")
      add_custom_target(${target}_jar ALL DEPENDS ${jar})
      set_property(GLOBAL PROPERTY TANDEM_LCM_JAR ${jar})
    else()
      message(STATUS "tandem: javac/jar or lcm.jar not found; lcm-spy types jar not built")
    endif()
  endif()
endfunction()
