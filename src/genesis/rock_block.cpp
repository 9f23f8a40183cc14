#include "genesis/rock_block.hpp"

#include <algorithm>
#include <cmath>

#include "core/rng.hpp"
#include "genesis/material.hpp"

namespace grainlab {

System make_rock_block(long n, MaterialType type, bool reverse_ids, bool loose) {
  const int side = std::max(4, static_cast<int>(std::lround(std::cbrt(static_cast<double>(n)))));
  const Real d = 2e-3, h = (loose ? 1.1 : 0.99) * d;
  System sys;
  sys.dim = 3;
  const Real span = side * h;
  sys.box.lo = Vec3(-0.5 * span, -0.5 * span, -0.1 * span);
  sys.box.hi = Vec3(1.5 * span, 1.5 * span, 1.1 * span);
  Rng rng(10000);
  Gid id = 0;
  for (int k = 0; k < side; ++k)
    for (int j = 0; j < side; ++j)
      for (int i = 0; i < side; ++i) {
        Vec3 x = (Vec3(i, j, k) + Vec3::Constant(0.5)) * h;
        for (int a = 0; a < 3; ++a) x[a] += rng.uniform(-0.02, 0.02) * h;
        const Gid count = static_cast<Gid>(side) * side * side;
        sys.particles.add(reverse_ids ? count - 1 - id : id, x, 0.5 * d * rng.uniform(0.9, 1.0), 2630.0, 3);
        ++id;
      }
  for (std::size_t i = 0; i < sys.particles.size(); ++i) sys.particles.x0[i] = sys.particles.x[i];
  MaterialSpec m;
  m.type = type;
  m.linear = {62e9, 2.5, 0.5};
  m.lnm = {62e9, 2.5, 0.5};
  m.igap = (loose ? 0.3 : 0.1) * d;
  m.pb_bemod = 62e9;
  m.pb_bkrat = 2.5;
  m.pb_mcf = 1.0;
  m.pb_ten = {157e6, 36e6};
  m.pb_coh = {157e6, 36e6};
  m.fj_B = 1.0;
  m.fj_ten = {35e6, 0.0};
  m.fj_coh = {350e6, 0.0};
  m.fj_fa = 0.0;
  m.cb_tens = {40e6, 0.0};
  m.cb_shear = {80e6, 0.0};
  m.sb_emod = 62e9;
  m.sb_krat = 2.5;
  m.sb_mcf = 1.0;
  m.sb_ten = {157e6, 36e6};
  m.sb_coh = {157e6, 36e6};
  m.sb_soft = 0.5;
  m.sb_cut = 0.5;
  m.sb_fric = 0.5;
  m.sb_bmul = 1.0;
  m.sb_tmul = 1.0;
  sys.set_linear({62e9, 2.5, 0.5, 0.0, 0.0});
  sys.neighbor.skin = 0.12 * d;
  sys.neighbor.sort_every = 20;
  sys.build_neighbors();
  install_interfaces(sys, m, 10001);
  sys.set_linear({62e9, 2.5, 0.5, 0.0, 0.0});
  const WallMaterial wm{62e9, 2.5, 0.0, 0.0, 0.0};
  const Real v = 0.05 * span;  // each platen: half of 0.1/s x H
  // The platens touch the lowest and the highest grain surfaces (no overlap: a quiet start).
  Real zlo = span, zhi = 0.0;
  for (std::size_t i = 0; i < sys.particles.size(); ++i) {
    zlo = std::min(zlo, sys.particles.x[i].z() - sys.particles.radius[i]);
    zhi = std::max(zhi, sys.particles.x[i].z() + sys.particles.radius[i]);
  }
  Wall bottom = Wall::plane("bottom", 0, Vec3(0, 0, zlo), Vec3::UnitZ(), wm);
  Wall top = Wall::plane("top", 1, Vec3(0, 0, zhi), -Vec3::UnitZ(), wm);
  bottom.velocity = Vec3(0, 0, v);
  top.velocity = Vec3(0, 0, -v);
  sys.walls = {bottom, top};
  sys.integration.local_damping = 0.7;
  sys.build_neighbors();
  sys.integration.dt = sys.safe_time_step(0.8);
  return sys;
}

}  // namespace grainlab
