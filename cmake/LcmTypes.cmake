# tandem_lcm_types(<target> <dir>)
# Generates C++ headers for every <dir>/*.lcm into the build tree (an INTERFACE library
# <target>), and, when Java is available, <target>.jar for lcm-spy. Nothing is written into
# the source tree.
find_program(LCM_GEN lcm-gen REQUIRED)

function(tandem_lcm_types target dir)
  file(GLOB lcm_files CONFIGURE_DEPENDS ${dir}/*.lcm)
  set(cpp_out ${CMAKE_BINARY_DIR}/lcmtypes/cpp)
  set(headers)
  foreach(f ${lcm_files})
    get_filename_component(name ${f} NAME_WE)
    list(APPEND headers ${cpp_out}/tandem/${name}.hpp)
  endforeach()
  add_custom_command(
    OUTPUT ${headers}
    COMMAND ${CMAKE_COMMAND} -E make_directory ${cpp_out}
    COMMAND ${LCM_GEN} --cpp --cpp-std=c++11 --cpp-hpath ${cpp_out} ${lcm_files}
    DEPENDS ${lcm_files}
    COMMENT "lcm-gen C++ headers for ${target}")
  add_custom_target(${target}_gen DEPENDS ${headers})
  add_library(${target} INTERFACE)
  add_dependencies(${target} ${target}_gen)
  target_include_directories(${target} SYSTEM INTERFACE ${cpp_out})
  target_link_libraries(${target} INTERFACE PkgConfig::LCM)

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
    else()
      message(STATUS "tandem: javac/jar or lcm.jar not found; lcm-spy types jar not built")
    endif()
  endif()
endfunction()
