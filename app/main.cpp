#include "bench/commands.hpp"
#include "serve/cmd_serve.hpp"

int main(int argc, char** argv) {
  return calbench::bench::run_cli(argc, argv, {{"serve", calbench::serve::add_serve_command}});
}
