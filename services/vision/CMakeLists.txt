tandem_service(vision SOURCES marker_tracker.cpp node.cpp LIBS tandem_camera_lib)
