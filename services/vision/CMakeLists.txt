tandem_service(vision SOURCES marker_pose.cpp edge_refinement.cpp marker_tracker.cpp node.cpp LIBS tandem_camera_lib)
