#include "bench/commands.hpp"

int main(int argc, char** argv) {
  return calbench::bench::run_cli(argc, argv);
}
