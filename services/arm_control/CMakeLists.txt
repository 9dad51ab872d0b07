tandem_service(arm_control SOURCES interaction_controller.cpp node.cpp)
