#include <handlab/server/cli.h>

#include <iostream>

int main(int argc, char** argv) {
  return handlab::server::run_cli(argc, argv, std::cout, std::cerr);
}
