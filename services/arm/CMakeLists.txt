tandem_service(arm SOURCES hover_arm.cpp joint_arm.cpp node.cpp tcp_link.cpp ur_rtde_client.cpp ur_rtde_node.cpp
  ur_rtde_protocol.cpp LIBS tandem_camera_model)
