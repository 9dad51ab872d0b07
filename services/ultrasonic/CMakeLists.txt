tandem_service(ultrasonic SOURCES beacon_model.cpp node.cpp marvelmind_parser.cpp)
