tandem_service(ekf SOURCES outlier_gate.cpp track_start.cpp side_slip.cpp filter.cpp node.cpp)
