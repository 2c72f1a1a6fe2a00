// Writes the bundled sample bursts (data/bursts/) and the format examples
// (data/formats/). Deterministic: the same build writes the same files.
// Usage: milltwin-gen-bursts DATA_DIR
#include <cstdio>
#include <filesystem>
#include <string>

#include "milltwin/synth/drive_burst.hpp"

namespace fs = std::filesystem;
using namespace milltwin::synth;

int main(int argc, char** argv) {
  if (argc != 2 || std::string(argv[1]) == "--help") {
    std::fprintf(stderr, "usage: milltwin-gen-bursts DATA_DIR\n"
                         "writes DATA_DIR/bursts/{almgo-400rpm,alb4c-400rpm}/*.csv and DATA_DIR/formats/*.csv\n");
    return argc == 2 ? 0 : 1;
  }
  const fs::path root = argv[1];
  std::uint64_t seed = 1;
  // 10 s bursts at increasing milling times (docs/science.md §6): Al·MgO is softer
  // than the steel media, Al·B4C has a harder component.
  for (const bool softer : {true, false}) {
    const fs::path dir = root / "bursts" / (softer ? "almgo-400rpm" : "alb4c-400rpm");
    fs::create_directories(dir);
    {
      std::FILE* f = std::fopen((dir / "batch.toml").c_str(), "w");
      if (!f) return 1;
      std::fprintf(f, "# What milltwin replay stores with this bundled batch (docs/science.md §2 and §6).\n"
                      "[batch]\nmill = \"Union Process 01HD attritor, 400 rpm\"\nmaterial = \"%s\"\n"
                      "powder_mass_g = 50\npowder_vs_media = \"%s\"\n",
                   softer ? "Al-MgO (70/30 vol, 1 wt% stearic acid)" : "Al-B4C", softer ? "softer" : "harder");
      std::fclose(f);
    }
    for (const double h : {0.25, 0.5, 1.0, 1.5, 2.0}) {
      char name[64];
      std::snprintf(name, sizeof name, "%s_400rpm_t%.2fh.csv", softer ? "almgo" : "alb4c", h);
      write_csv((dir / name).string(), synthesize_drive_burst(batch_burst_params(softer, h, seed++)));
      std::printf("%s\n", (dir / name).c_str());
    }
  }
  // 1 s records in each accepted layout.
  const fs::path fmt = root / "formats";
  fs::create_directories(fmt);
  DriveBurstParams p;
  p.duration_s = 1;
  p.seed = 100;
  const DriveBurst b = synthesize_drive_burst(p);
  struct Example { const char* name; CsvStyle style; };
  const Example examples[] = {
      {"comma.csv", {}},
      {"semicolon_bom_crlf.csv", {';', true, true, false, true, false, true}},
      {"tab_ms.tsv", {'\t', false, false, true, true, false, true}},
      {"no_power_extra_column.csv", {',', false, false, false, false, true, false}},
  };
  for (const auto& e : examples) {
    write_csv((fmt / e.name).string(), b, e.style);
    std::printf("%s\n", (fmt / e.name).c_str());
  }
  return 0;
}
