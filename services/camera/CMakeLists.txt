tandem_service(camera SOURCES marker_renderer.cpp image_codec.cpp frame_grabber.cpp media.cpp node.cpp
  LIBS tandem_camera_model ${CMAKE_DL_LIBS})
# OpenCV's videoio and imgcodecs, loaded by media() on first use (media.hpp says why), beside the
# executables: build/bin here, libexec/tandem installed (cmake/Install.cmake)
find_package(OpenCV REQUIRED COMPONENTS core imgcodecs videoio)
add_library(tandem_media MODULE media_module.cpp)
target_include_directories(tandem_media PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_include_directories(tandem_media SYSTEM PRIVATE ${OpenCV_INCLUDE_DIRS})
target_link_libraries(tandem_media PRIVATE opencv_core opencv_imgcodecs opencv_videoio)
set_target_properties(tandem_media PROPERTIES PREFIX "" LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
# every symbol resolved by its own libraries: not by whatever the loading program happens to link
target_link_options(tandem_media PRIVATE -Wl,--no-undefined)
# every program with the camera's code gets the module built with it
add_dependencies(tandem_camera_lib tandem_media)
# the renderer's per-pixel loops select instead of branching; GCC vectorises them only when a
# floating-point compare may not trap (nothing here traps)
set_source_files_properties(marker_renderer.cpp PROPERTIES COMPILE_OPTIONS -fno-trapping-math)
