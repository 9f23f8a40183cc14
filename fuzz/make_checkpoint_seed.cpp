// Writes the checkpoint fuzz seed (docs/fuzzing.md): 4 flat-jointed spheres in a 2 x 2 square,
// pulled apart for 50 steps, as a complete checkpoint of the current format. Run it again
// whenever kCheckpointFormat changes:
//   cmake --build build --target grainlab_fuzz_seed
//   build/grainlab_fuzz_seed fuzz/corpus/checkpoint/flat_joint_4.grainlab
//   cp fuzz/corpus/checkpoint/flat_joint_4.grainlab fuzz/regressions/checkpoint/intact_flat_joint_4.grainlab
#include <cstdio>

#include "genesis/material.hpp"
#include "io/checkpoint.hpp"
#include "physics/system.hpp"

using namespace grainlab;

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: %s OUT.grainlab\n", argv[0]);
    return 2;
  }
  System s;
  s.dim = 3;
  s.box.dim = 3;
  s.box.lo = Vec3(-1e-3, -1e-3, -1e-3);
  s.box.hi = Vec3(3e-3, 3e-3, 1e-3);
  const Real r = 0.5e-3;
  Gid id = 0;
  for (int y = 0; y < 2; ++y)
    for (int x = 0; x < 2; ++x) s.particles.add(id++, Vec3(x * 2 * r, y * 2 * r, 0.0), r, 2650.0, 3);
  MaterialSpec m;
  m.type = MaterialType::FlatJointed;
  m.fj_B = 0.8;
  m.fj_G = 0.1;
  m.fj_gap = {1e-6, 0.0};
  m.fj_ten = {2e4, 1e4};
  m.fj_coh = {2e4, 1e4};
  m.fj_rmul_code = 1;
  m.linear = {1e8, 1.5, 0.5};
  s.set_linear({1e8, 1.5, 0.5, 0.0, 0.0});
  s.neighbor.skin = 0.1 * r;
  s.build_neighbors();  // interfaces are installed on the pairs of the list
  install_interfaces(s, m, 1);
  s.build_neighbors();
  s.integration.dt = 0.2 * s.critical_time_step();
  for (std::size_t i = 0; i < s.particles.size(); ++i) s.particles.v[i] = 0.05 * (s.particles.x[i] - Vec3(r, r, 0.0)) / r;
  for (int k = 0; k < 50; ++k) s.advance();
  CheckpointHeader h;
  h.version = "seed";
  h.revision = "seed";
  h.scenario = "flat_joint_4";
  h.driver = "fuzz";
  h.step = s.step;
  h.time = s.time;
  h.threads = 1;
  write_checkpoint(argv[1], h, s, "", "");
  std::printf("%s: %zu interfaces, step %lld\n", argv[1], s.interface_count(), static_cast<long long>(s.step));
  return 0;
}
