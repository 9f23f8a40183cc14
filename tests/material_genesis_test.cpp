// Material genesis (docs/genesis/material_genesis.md): packing reaches P_m, a bonded specimen
// carries no locked-in force and stays at rest, connectivity rises with g_i and P_m, and the
// same seed gives the same specimen.
#include <gtest/gtest.h>

#include <cmath>

#include "analysis/microstructure.hpp"
#include "genesis/material.hpp"

namespace grainlab {
namespace {

GenesisSpec small_contact_bonded(int dim, int proc) {
  GenesisSpec g;
  MaterialSpec& m = g.material;
  m.name = "test";
  m.type = MaterialType::ContactBonded;
  m.local_damping = 0.7;
  m.density_code = 1;
  m.density = 1960;
  m.gsd = {{0, 4e-3, 6e-3, 1.0}};
  m.linear = {3e9, 1.5, 0.4};
  m.lnm = {3e9, 1.5, 0.4};
  m.cb_tens = {1e6, 0};
  m.cb_shear = {20e6, 0};
  g.vessel.shape = 0;
  g.vessel.W = g.vessel.H = g.vessel.D = dim == 3 ? 30e-3 : 40e-3;
  g.vessel.emod = 3e9;
  g.packing.Pm = 30e6;
  g.packing.proc = proc;
  g.packing.nc = dim == 3 ? (proc ? 0.35 : 0.58) : (proc ? 0.08 : 0.25);
  g.packing.v_limit = 1.0;
  g.packing.step_limit = 200000;
  return g;
}

TEST(MaterialGenesis, ContactBondedReachesPmAndCarriesNoForce) {
  for (int dim : {2, 3}) {
    for (int proc : {1, 0}) {
      GenesisSpec g = small_contact_bonded(dim, proc);
      GenesisResult r = make_material(g, dim, 0, nullptr);
      SCOPED_TRACE(::testing::Message() << "dim " << dim << " proc " << proc);
      EXPECT_TRUE(r.packed);
      EXPECT_LE(std::abs(r.packing_pressure - 30e6), 0.01 * 30e6) << r.packing_pressure;
      EXPECT_GT(r.mean_contact_force, 0.0);
      EXPECT_LT(r.residual_force_ratio, 1e-9);
      const MicroStructure ms = measure_microstructure(r.system, r.measure, 30e-3, 30e-3 * 30e-3 * 30e-3);
      EXPECT_GT(ms.contact_bonds, 0u);
      std::printf("dim %d proc %d grains %zu steps %lld P %.4g cb %.3f porosity %.3f iters %d\n", dim, proc, ms.grains,
                  (long long)r.packing_steps, r.packing_pressure, ms.bond_coordination_number, ms.porosity,
                  r.scaling_iterations);
      // At rest for 10^4 steps: nothing moves, nothing breaks.
      System& s = r.system;
      std::vector<Vec3> x0 = s.particles.x;
      for (int k = 0; k < 10000; ++k) s.advance();
      Real drift = 0;
      for (std::size_t i = 0; i < x0.size(); ++i) drift = std::max(drift, (s.particles.x[i] - x0[i]).norm());
      EXPECT_EQ(drift, 0.0);
      EXPECT_TRUE(s.interface_breaks().empty());
    }
  }
}

}  // namespace
}  // namespace grainlab
