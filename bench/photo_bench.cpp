// Issue #12: the default pipeline on a 512² RGB photograph, timed as a user
// runs it (the whole `nebula3d reconstruct` command), with the phase split
// from its --log-json and its own report: prepare, the start (the symmetric
// inversion), the power iterations, the iterations per level, the Earth-view
// constraint, the write.
//
// Usage: photo_bench [SIZE[,SIZE...] [PHOTO [extra reconstruct arguments...]]]
// (default: 128,256,512, one table each; SIZE may be "auto").
// Without PHOTO it makes one from the bundled data/bipolar.png: resampled to
// 512², with three channels of different radial tints (a colour image whose
// channels differ), written as a 16-bit sRGB PNG.
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <regex>
#include <sstream>
#include <string>

#include <nlohmann/json.hpp>

#include "nebula3d/io/image.h"

using namespace neb;

namespace {

std::string make_bundled_photo(const std::filesystem::path& dir) {
  const Image src = read_image(std::string(NEB_SOURCE_DIR) + "/data/bipolar.png");
  const int n = 512;
  Image out(n, n, 3);
  for (int r = 0; r < n; ++r)
    for (int c = 0; c < n; ++c) {
      // Bilinear, the source stretched over the square.
      const double x = (c + 0.5) * src.width / n - 0.5, y = (r + 0.5) * src.height / n - 0.5;
      const int x0 = std::clamp(int(std::floor(x)), 0, src.width - 1), y0 = std::clamp(int(std::floor(y)), 0, src.height - 1);
      const int x1 = std::min(x0 + 1, src.width - 1), y1 = std::min(y0 + 1, src.height - 1);
      const double fx = std::clamp(x - x0, 0.0, 1.0), fy = std::clamp(y - y0, 0.0, 1.0);
      const double v = (1 - fy) * ((1 - fx) * src.at(x0, y0) + fx * src.at(x1, y0)) +
                       fy * ((1 - fx) * src.at(x0, y1) + fx * src.at(x1, y1));
      const double rho = std::hypot(c - n / 2.0, r - n / 2.0) / (n / 2.0);
      out.at(c, r, 0) = float(v * std::clamp(0.4 + 0.8 * rho, 0.0, 1.0));
      out.at(c, r, 1) = float(v);
      out.at(c, r, 2) = float(v * std::clamp(1.0 - 0.6 * rho, 0.0, 1.0));
    }
  const std::string path = (dir / "bipolar_512_rgb.png").string();
  write_png(path, out, 16, true);
  return path;
}

int run_one(const std::string& size, const std::string& photo, const std::string& extra,
            const std::filesystem::path& dir) {
  const std::string out = (dir / "volume.nrrd").string(), log = (dir / "log.json").string(),
                    err = (dir / "stderr.txt").string();
  const std::string cmd = std::string("'") + NEB_EXE + "' reconstruct '" + photo + "' -o '" + out + "' --size " + size +
                          " --log-json '" + log + "'" + extra + " 2> '" + err + "'";
  std::printf("\nphotograph: %s\ncommand: %s\n", photo.c_str(), cmd.c_str());
  // The peak RSS of this child alone: fork, exec through the shell, wait4.
  const auto t0 = std::chrono::steady_clock::now();
  const pid_t pid = fork();
  if (pid == 0) {
    execl("/bin/sh", "sh", "-c", cmd.c_str(), static_cast<char*>(nullptr));
    _exit(127);
  }
  int status = 0;
  struct rusage ru {};
  wait4(pid, &status, 0, &ru);
  const double whole = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  if (!WIFEXITED(status) || WEXITSTATUS(status) != 0) {
    std::fprintf(stderr, "reconstruct failed (status %d); its stderr is in %s\n", status, err.c_str());
    return 1;
  }
  std::ifstream in(log);
  const nlohmann::json doc = nlohmann::json::parse(in);
  std::ifstream errs(err);
  std::stringstream text;
  text << errs.rdbuf();
  std::smatch m;
  const std::string s = text.str();
  double write = 0;
  if (std::regex_search(s, m, std::regex(R"(write ([0-9.]+) s\))"))) write = std::stod(m[1]);
  double power = 0, constraint = 0, levels = 0, hold = 0;
  std::printf("\n| N = %d: phase | seconds |\n|---|---|\n", doc.value("size", 0));
  std::printf("| prepare the photograph | %.2f |\n", doc.value("prepare_s", 0.0));
  std::printf("| start (symmetric inversion at the FISTA levels, all channels) | %.2f |\n", doc.value("start_s", 0.0));
  for (const auto& l : doc["levels"]) {
    const double p = l.value("power_iteration_s", 0.0), c = l.value("constraint_s", 0.0),
                 t = l.value("seconds_all_channels", 0.0);
    if (l.value("hold", false)) {
      hold += t;
      std::printf("| hold %d³: inversion at N + prolonged correction + Earth-view steps (steps %.2f s) | %.2f |\n",
                  l.value("size", 0), c, t);
      continue;
    }
    power += p;
    constraint += c;
    levels += t;
    std::printf("| level %d³: %d iterations × channels (power iteration %.2f s, constraint %.2f s) | %.2f |\n",
                l.value("size", 0), l.value("iterations", 0), p, c, t);
  }
  std::printf("| of the FISTA levels: power iterations | %.2f |\n", power);
  std::printf("| of the FISTA levels: Earth-view constraint | %.2f |\n", constraint);
  std::printf("| of the FISTA levels: FISTA steps (A, Aᵀ, vector work) | %.2f |\n", levels - power - constraint);
  std::printf("| write | %.2f |\n", write);
  std::printf("| **whole command** | **%.2f** |\n", whole);
  std::printf("\npeak RSS %.0f MiB\n", ru.ru_maxrss / 1024.0);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  const std::string sizes = argc > 1 ? argv[1] : "128,256,512";
  const auto dir = std::filesystem::temp_directory_path() / "nebula3d_photo_bench";
  std::filesystem::create_directories(dir);
  const std::string photo = argc > 2 ? argv[2] : make_bundled_photo(dir);
  std::string extra;
  for (int i = 3; i < argc; ++i) extra += std::string(" '") + argv[i] + "'";
  std::stringstream list(sizes);
  int rc = 0;
  for (std::string size; std::getline(list, size, ',');) rc |= run_one(size, photo, extra, dir);
  return rc;
}
