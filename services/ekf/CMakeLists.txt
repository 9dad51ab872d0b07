tandem_service(ekf SOURCES outlier_gate.cpp filter.cpp node.cpp)
