#include "app/commands.hpp"
#include "core/heap.hpp"

int main(int argc, char** argv) {
  calbench::core::use_huge_pages_for_the_heap();
  return calbench::cli::run_cli(argc, argv);
}
