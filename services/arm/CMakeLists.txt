tandem_service(arm SOURCES hover_arm.cpp joint_arm.cpp node.cpp LIBS tandem_camera_model)
