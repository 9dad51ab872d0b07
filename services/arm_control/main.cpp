#include "node.hpp"

#include <tandem/service_main.hpp>

int main(int argc, char** argv) { return tandem::service_main(argc, argv, tandem::arm_control::arm_control_spec()); }
