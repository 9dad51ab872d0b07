tandem_service(imu SOURCES imu_model.cpp node.cpp)
