// tandem_interaction: the paper's Figs. 2-3 (interaction mode past the two-link arm) as CSVs
// and a plot: `tandem interaction OUT_DIR`.
#include "interaction_figure.hpp"

#include <tandem/cli.hpp>

#include <CLI/CLI.hpp>

#include <cstdio>
#include <filesystem>
#include <iostream>

int main(int argc, char** argv) {
  CLI::App app{"The interaction mode past the planar two-link arm (the paper's Figs. 2-3): CSVs in OUT_DIR"};
  std::string out;
  app.add_option("out_dir", out, "output folder (made if missing)")->required();
  tandem::cli::parse(app, argc, argv);
  try {
    std::filesystem::create_directories(out);
    for (const char* d : {"vertical", "horizontal"}) {
      const tandem::InteractionRun r = tandem::run_interaction_figure(d);
      tandem::write_csv(r, out + "/" + d + ".csv");
      // the mode changes, as the figures show them
      int last = -1;
      for (const auto& s : r.samples) {
        if (static_cast<int>(s.mode) == last) continue;
        last = static_cast<int>(s.mode);
        std::printf("%-10s %6.2f s  %-12s d_rel %.3f m  point (%.2f, %.2f)\n", d, s.t_s,
                    tandem::arm_control::to_string(s.mode), s.d_rel, s.point.x(), s.point.y());
      }
    }
  } catch (const std::exception& e) {
    std::cerr << "interaction: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
