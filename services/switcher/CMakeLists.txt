tandem_service(switcher SOURCES position_switch.cpp node.cpp)
