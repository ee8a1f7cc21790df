// SPDX-License-Identifier: BSD-3-Clause
// mobarm_fmu_describe KIND VERSION OUT: writes modelDescription.xml of model KIND (plant |
// closed_loop) for FMI VERSION (2 | 3); the build packs it with the shared library into an .fmu.
#include <cstdio>
#include <cstring>
#include <fstream>
#include <string>

#include "fmu_model.hpp"

int main(int argc, char** argv) {
  if (argc != 4) {
    std::fprintf(stderr, "usage: %s plant|closed_loop 2|3 modelDescription.xml\n", argv[0]);
    return 2;
  }
  const std::string kind = argv[1], version = argv[2];
  if ((kind != "plant" && kind != "closed_loop") || (version != "2" && version != "3")) {
    std::fprintf(stderr, "%s: expected plant|closed_loop and 2|3, got %s %s\n", argv[0], argv[1], argv[2]);
    return 2;
  }
  const auto k = kind == "plant" ? mobarm::fmu::Kind::kPlant : mobarm::fmu::Kind::kClosedLoop;
  std::ofstream out(argv[3], std::ios::binary);
  out << mobarm::fmu::model_description(k, version == "3" ? 3 : 2);
  return out.good() ? 0 : 1;
}
