tandem_service(wheel_odometry SOURCES odometry.cpp node.cpp)
