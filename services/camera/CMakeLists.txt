tandem_service(camera SOURCES marker_renderer.cpp image_codec.cpp node.cpp LIBS tandem_camera_model)
