tandem_service(sim_world SOURCES path.cpp world.cpp node.cpp)
