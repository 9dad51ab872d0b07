#include "node.hpp"

#include <tandem/service_main.hpp>

int main(int argc, char** argv) { return tandem::service_main(argc, argv, tandem::switcher::switcher_spec()); }
