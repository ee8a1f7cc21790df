// SPDX-License-Identifier: BSD-3-Clause
// mobarm_fmu_describe KIND VERSION OUT: writes modelDescription.xml of model KIND (plant |
// closed_loop) for FMI VERSION (2 | 3); the build packs it with the shared library into an .fmu.
// The text comes from the library itself (the function `mobarm fmu` calls too), so the model is
// compiled once and the description is the binary's own.
#include <cstdio>
#include <cstring>
#include <fstream>
#include <string>

extern "C" const char* mobarm_fmu_model_description(int kind, int version);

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
  const char* text = mobarm_fmu_model_description(kind == "plant" ? 0 : 1, version == "3" ? 3 : 2);
  if (text == nullptr) {
    std::fprintf(stderr, "%s: the library gave no model description for %s %s\n", argv[0], argv[1], argv[2]);
    return 1;
  }
  std::ofstream out(argv[3], std::ios::binary);
  out << text;
  return out.good() ? 0 : 1;
}
