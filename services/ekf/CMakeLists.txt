tandem_service(ekf SOURCES outlier_gate.cpp track_start.cpp filter.cpp node.cpp)
