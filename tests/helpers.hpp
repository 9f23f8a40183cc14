#pragma once
// Small builders shared by the tests.
#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include "physics/system.hpp"

namespace grainlab::test {

// An open (non-periodic) 3D or 2D system with a big domain and the linear law.
inline System open_system(int dim, const LinearContact::Params& law, Real half_extent = 1.0) {
  System s;
  s.dim = dim;
  s.box.dim = dim;
  s.box.lo = Vec3(-half_extent, -half_extent, dim == 3 ? -half_extent : -0.5);
  s.box.hi = Vec3(half_extent, half_extent, dim == 3 ? half_extent : 0.5);
  s.set_linear(law);
  s.neighbor.skin = 1e-4;
  return s;
}

// Least-squares slope of y(t).
inline double slope(const std::vector<double>& t, const std::vector<double>& y) {
  double st = 0, sy = 0, stt = 0, sty = 0;
  const double n = static_cast<double>(t.size());
  for (std::size_t k = 0; k < t.size(); ++k) {
    st += t[k];
    sy += y[k];
    stt += t[k] * t[k];
    sty += t[k] * y[k];
  }
  return (n * sty - st * sy) / (n * stt - st * st);
}

inline std::string source_dir() { return GRAINLAB_SOURCE_DIR; }
inline std::string binary() { return GRAINLAB_BINARY; }
// A whole file, as bytes (empty when it cannot be read).
inline std::string read_bytes(const std::filesystem::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

// Runs the grainlab binary with args; returns its exit status and fills out with stdout+stderr.
inline int run_cli(const std::string& args, std::string& out) {
  const std::filesystem::path log =
      std::filesystem::temp_directory_path() / ("grainlab-cli-" + std::to_string(::getpid()) + ".log");
  const std::string cmd = binary() + " " + args + " > " + log.string() + " 2>&1";
  const int rc = std::system(cmd.c_str());
  out = read_bytes(log);
  std::filesystem::remove(log);
  return WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
}

}  // namespace grainlab::test
