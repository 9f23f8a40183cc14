#pragma once
// Specimens and readers shared by the lab-test tests (compression_test, labtests_test).
#include <fmt/format.h>
#include <unistd.h>

#include <Eigen/Dense>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "genesis/material.hpp"
#include "io/scenario.hpp"
#include "io/specimen.hpp"
#include "lab/runner.hpp"

namespace grainlab::test {

namespace fs = std::filesystem;


// A 2D hexagonal lattice of touching disks (rows along x), contact-bonded with strengths that
// never break: under uniform strain every contact deforms affinely (one grain per cell, a centre
// of symmetry: no grain rotates), so the plane stiffness is
//   C_ijkl = (1/A) sum over the three bond directions n, length l = 2R, of
//            l^2 [kn n_i n_j n_k n_l + ks (delta_ik n_j n_l - n_i n_j n_k n_l)]
// with A = (sqrt(3)/2) l^2 (unit thickness), kn = E* (A_c = 2R, L = 2R), ks = kn / kappa*.
inline void hexagonal_constants(Real kn, Real ks, Real& E, Real& nu) {
  const Real l = 1.0;  // C does not depend on l in 2D (per unit thickness)
  const Real area = 0.5 * std::sqrt(3.0) * l * l;
  Eigen::Matrix3d C = Eigen::Matrix3d::Zero();  // Voigt: xx, yy, xy (engineering shear)
  for (int k = 0; k < 3; ++k) {
    const Real a = k * kPi / 3.0;
    const Eigen::Vector2d n(std::cos(a), std::sin(a));
    auto c4 = [&](int i, int j, int p, int q) {
      const Real d = (i == p) ? 1.0 : 0.0;
      return l * l * (kn * n[i] * n[j] * n[p] * n[q] + ks * (d * n[j] * n[q] - n[i] * n[j] * n[p] * n[q])) / area;
    };
    const int vi[3][2] = {{0, 0}, {1, 1}, {0, 1}};
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) {
        // Symmetrised over the strain indices (engineering shear strain gamma = 2 eps_xy).
        const Real v = c < 2 ? c4(vi[r][0], vi[r][1], vi[c][0], vi[c][1])
                             : 0.5 * (c4(vi[r][0], vi[r][1], 0, 1) + c4(vi[r][0], vi[r][1], 1, 0));
        C(r, c) += v;
      }
  }
  const Eigen::Matrix3d S = C.inverse();
  E = 1.0 / S(1, 1);
  nu = -S(0, 1) / S(1, 1);
}

// A 2D hexagonal lattice of nx x ny touching disks of radius R (rows along x, centred at the
// origin), contact-bonded with strengths that never break, written as a specimen file.
inline std::string write_lattice_specimen(int nx, int ny, Real R, Real emod, Real krat) {
  System s;
  s.dim = 2;
  s.box.dim = 2;
  s.box.lo = Vec3(-1, -1, -0.5);
  s.box.hi = Vec3(1, 1, 0.5);
  Gid id = 0;
  const Real l = 2.0 * R, h = std::sqrt(3.0) * R;
  for (int j = 0; j < ny; ++j)
    for (int i = 0; i < nx; ++i) {
      const Real x = (i + 0.5 * (j % 2)) * l - 0.5 * nx * l, y = j * h - 0.5 * (ny - 1) * h;
      s.particles.add(id++, Vec3(x, y, 0), R, 2650.0, 2);
    }
  s.integration.local_damping = 0.7;
  s.neighbor.skin = 0.1 * R;
  s.set_linear({emod, krat, 0.5, 0.0, 0.0});
  s.build_neighbors();
  MaterialSpec m;
  m.type = MaterialType::ContactBonded;
  m.linear = {emod, krat, 0.5};
  m.igap = 1e-9 * R;
  m.cb_tens = {1e15, 0};
  m.cb_shear = {1e15, 0};
  install_interfaces(s, m, 10000);
  // One file per process and lattice (ctest runs tests in parallel processes).
  const std::string path =
      (fs::temp_directory_path() / fmt::format("grainlab_hex_lattice_{}_{}x{}.specimen.json", ::getpid(), nx, ny)).string();
  write_specimen(path, s, {{"material", "hex"}, {"material_type", "contact-bonded"},
                           {"vessel", {{"mv_shape", 0}, {"mv_emod", 20.0 * emod}, {"mv_insetLFac", 0.6}, {"mv_insetDFac", 0.6}}}});
  return path;
}

// A 2D contact-bonded sandstone-like specimen (SS_ContactBonded's microproperties) made by
// material genesis in a W x H rectangle of grains of diameters d_lo to d_up; returns the
// specimen file's path. One folder per process: ctest runs tests in parallel processes.
inline std::string make_sandstone_2d(const std::string& name, Real W, Real H, Real d_lo, Real d_up) {
  const std::string dir = (fs::temp_directory_path() / fmt::format("grainlab_{}_{}", name, ::getpid())).string();
  const std::string genesis = fmt::format(R"(
[scenario]
name = "{}"
dimension = 2
[material]
cm_matType = 1
cm_localDampFac = 0.7
cm_densityCode = 1
cm_densityVal = 1960.0
cm_Dlo = [{}]
cm_Dup = [{}]
cbm_emod = 3.0e9
cbm_krat = 1.5
cbm_fric = 0.4
cbm_tens_m = 1.0e6
cbm_shears_m = 20.0e6
lnm_emod = 3.0e9
lnm_krat = 1.5
lnm_fric = 0.4
[vessel]
mv_H = {}
mv_W = {}
mv_emod = 3.0e9
[packing]
pk_Pm = 30.0e6
pk_procCode = 1
pk_stepLimit = 200000
[output]
snapshots = false
report = false
)",
                                          name, d_lo, d_up, H, W);
  const Scenario g = parse_scenario(genesis, name + ".toml");
  RunOptions o;
  o.out_dir = dir;
  const nlohmann::json s = run_scenario(g, o);
  return dir + "/" + s["specimen_file"].get<std::string>();
}

// A small specimen, 30 x 50 mm of 4-6 mm grains (70 grains), made once per process.
inline const std::string& small_specimen() {
  static const std::string path = make_sandstone_2d("ct_specimen", 30.0e-3, 50.0e-3, 4.0e-3, 6.0e-3);
  return path;
}

// A block 40 x 40 mm of 2-3 mm grains (about 250 grains), made once per process: the block the
// Brazilian disk is carved from.
inline const std::string& block_specimen() {
  static const std::string path = make_sandstone_2d("block_specimen", 40.0e-3, 40.0e-3, 2.0e-3, 3.0e-3);
  return path;
}

// A 2D unconfined compression test of small_specimen() into `out`, with snapshots and the
// report (the report tests' run).
inline nlohmann::json run_small_ucs_with_report(const std::string& out) {
  const std::string text = fmt::format(
      "[scenario]\nname = \"report_ucs\"\ndimension = 2\n[specimen]\nfile = \"{}\"\n[compression]\nct_eRate = 0.2\n"
      "[integration]\nsafety = 0.2\n[output]\nhistory_every = 100\nreport = true\nsnapshots = true\n",
      small_specimen());
  RunOptions o;
  o.out_dir = out;
  return run_scenario(parse_scenario(text, "report_ucs.toml"), o);
}

inline std::vector<std::vector<std::string>> read_csv(const std::string& path) {
  std::ifstream in(path);
  std::vector<std::vector<std::string>> rows;
  std::string line;
  while (std::getline(in, line)) {
    std::vector<std::string> cells;
    std::stringstream ss(line);
    std::string c;
    while (std::getline(ss, c, ',')) cells.push_back(c);
    rows.push_back(cells);
  }
  return rows;
}

}  // namespace grainlab::test
