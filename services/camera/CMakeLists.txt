tandem_service(camera SOURCES marker_renderer.cpp image_codec.cpp frame_grabber.cpp node.cpp LIBS tandem_camera_model)
# the renderer's per-pixel loops select instead of branching; GCC vectorises them only when a
# floating-point compare may not trap (nothing here traps)
set_source_files_properties(marker_renderer.cpp PROPERTIES COMPILE_OPTIONS -fno-trapping-math)
