tandem_service(ultrasonic SOURCES beacon_model.cpp node.cpp marvelmind_parser.cpp marvelmind_source.cpp
  marvelmind_node.cpp serial_port.cpp recorded_stream.cpp)
