#include "lab/labtest.hpp"

#include <fmt/format.h>

#include <cmath>
#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <unordered_map>

#include "analysis/fit.hpp"
#include "core/error.hpp"
#include "genesis/material.hpp"
#include "io/checkpoint.hpp"
#include "io/specimen.hpp"
#include "lab/genesis_run.hpp"
#include "parallel/communicator.hpp"

namespace grainlab {

namespace {

using nlohmann::json;

Vec3 vec(const json& j) { return Vec3(j.at(0).get<double>(), j.at(1).get<double>(), j.at(2).get<double>()); }

bool inside(const CarveSpec& c, const Vec3& d) {
  if (c.shape == "cuboid") return std::abs(d.x()) <= 0.5 * c.W && std::abs(d.y()) <= 0.5 * c.D && std::abs(d.z()) <= 0.5 * c.H;
  if (c.shape == "cylinder") return std::hypot(d.x(), d.y()) <= 0.5 * c.W && std::abs(d.z()) <= 0.5 * c.H;
  if (c.shape == "rectangle") return std::abs(d.x()) <= 0.5 * c.W && std::abs(d.y()) <= 0.5 * c.H;
  return std::hypot(d.x(), d.y()) <= 0.5 * c.W;  // disk
}

}  // namespace

std::size_t carve_specimen_json(json& j, const CarveSpec& c, int dim) {
  json& p = j.at("particles");
  const std::size_t n = p.at("gid").size();
  Vec3 lo = Vec3::Constant(1e300), hi = Vec3::Constant(-1e300);
  for (std::size_t i = 0; i < n; ++i) {
    const Vec3 x = vec(p["x"][i]);
    const Real r = p["radius"][i];
    lo = lo.cwiseMin(x - Vec3::Constant(r));
    hi = hi.cwiseMax(x + Vec3::Constant(r));
  }
  if (dim == 2) lo.z() = hi.z() = 0.0;
  const Vec3 center = c.center ? *c.center : Vec3(0.5 * (lo + hi));
  // The shape must lie inside the block's grain extents, to within a quarter of the mean grain
  // radius (a block made in a vessel of the carving's size spans it to round-off, and the carving
  // keeps grains by their centres, which lie a radius inside).
  Real mean_r = 0.0;
  for (std::size_t i = 0; i < n; ++i) mean_r += p["radius"][i].get<double>();
  mean_r /= static_cast<Real>(std::max<std::size_t>(1, n));
  Vec3 half = Vec3::Zero();
  if (c.shape == "cuboid") half = 0.5 * Vec3(c.W, c.D, c.H);
  else if (c.shape == "cylinder") half = 0.5 * Vec3(c.W, c.W, c.H);
  else if (c.shape == "rectangle") half = 0.5 * Vec3(c.W, c.H, 0.0);
  else half = 0.5 * Vec3(c.W, c.W, 0.0);
  for (int a = 0; a < dim; ++a) {
    const Real tol = 0.25 * mean_r;
    if (center[a] - half[a] < lo[a] - tol || center[a] + half[a] > hi[a] + tol)
      throw InputError(Diagnostic{"", 0, 0, "specimen.carve", c.shape,
                                  fmt::format("the carved {} ({} along {}: {:.6g} to {:.6g} m) does not fit in the block, whose grains span "
                                              "{:.6g} to {:.6g} m",
                                              c.shape, a == 2 || (dim == 2 && a == 1 && c.shape == "rectangle") ? "height" : "extent",
                                              "xyz"[a], center[a] - half[a], center[a] + half[a], lo[a], hi[a])});
  }
  std::vector<char> keep(n, 0);
  std::unordered_map<Gid, std::size_t> index;
  std::size_t kept = 0;
  for (std::size_t i = 0; i < n; ++i) {
    Vec3 d = vec(p["x"][i]) - center;
    if (dim == 2) d.z() = 0.0;
    keep[i] = inside(c, d) ? 1 : 0;
    kept += keep[i];
    index[p["gid"][i].get<Gid>()] = i;
  }
  if (kept == 0)
    throw InputError(Diagnostic{"", 0, 0, "specimen.carve", c.shape, "keeps no grain: the carving shape holds no grain centre"});
  json np = json::object();
  for (auto it = p.begin(); it != p.end(); ++it) {
    json a = json::array();
    for (std::size_t i = 0; i < n; ++i)
      if (keep[i]) a.push_back(it.value()[i]);
    np[it.key()] = std::move(a);
  }
  // An interface (or a saved contact) stays when both grains stay and it does not pass through a
  // periodic boundary (the carved specimen is not periodic).
  const Vec3 blo = vec(j.at("box").at("lo")), bhi = vec(j.at("box").at("hi"));
  bool periodic[3];
  for (int a = 0; a < 3; ++a) periodic[a] = j["box"]["periodic"][a].get<bool>();
  auto stays = [&](Gid a, Gid b) {
    const auto ia = index.find(a), ib = index.find(b);
    if (ia == index.end() || ib == index.end() || !keep[ia->second] || !keep[ib->second]) return false;
    const Vec3 d = vec(p["x"][ib->second]) - vec(p["x"][ia->second]);
    for (int q = 0; q < dim; ++q)
      if (periodic[q] && std::abs(d[q]) > 0.5 * (bhi[q] - blo[q])) return false;
    return true;
  };
  if (j.contains("interfaces")) {
    json& it = j["interfaces"];
    json gi = json::array(), gj = json::array(), st = json::array();
    for (std::size_t k = 0; k < it.at("gi").size(); ++k)
      if (stays(it["gi"][k].get<Gid>(), it["gj"][k].get<Gid>())) {
        gi.push_back(it["gi"][k]);
        gj.push_back(it["gj"][k]);
        st.push_back(it["state"][k]);
      }
    it["gi"] = std::move(gi);
    it["gj"] = std::move(gj);
    it["state"] = std::move(st);
  }
  if (j.contains("pair_law") && j["pair_law"].contains("contacts")) {
    json cs = json::array();
    for (const json& ct : j["pair_law"]["contacts"])
      if (stays(ct.at(0).get<Gid>(), ct.at(1).get<Gid>())) cs.push_back(ct);
    j["pair_law"]["contacts"] = std::move(cs);
  }
  j["particles"] = std::move(np);
  j["walls"] = json::array();
  j["box"]["periodic"] = {false, false, false};
  json& meta = j["meta"];
  meta["carved"] = {{"shape", c.shape}, {"H", c.H}, {"W", c.W}, {"D", c.shape == "cuboid" ? c.D : dim == 2 ? 1.0 : c.W},
                    {"center", {center.x(), center.y(), center.z()}}, {"removed", n - kept}};
  return n - kept;
}

SpecimenGeometry specimen_geometry(const System& sys, const json& meta) {
  SpecimenGeometry g;
  const auto& P = sys.particles;
  g.lo = Vec3::Constant(1e300);
  g.hi = Vec3::Constant(-1e300);
  for (std::size_t i = 0; i < P.size(); ++i) {
    g.lo = g.lo.cwiseMin(P.x[i] - Vec3::Constant(P.radius[i]));
    g.hi = g.hi.cwiseMax(P.x[i] + Vec3::Constant(P.radius[i]));
  }
  if (sys.dim == 2) g.lo.z() = g.hi.z() = 0.0;
  if (meta.contains("carved")) {
    const json& c = meta["carved"];
    g.carved = true;
    g.shape = c.at("shape");
    g.center = vec(c.at("center"));
    g.H = c.at("H");
    g.W = c.at("W");
    g.D = c.at("D");
    if (g.shape == "disk") g.H = g.W;
    return g;
  }
  const json v = meta.value("vessel", json::object());
  const int shape = v.value("mv_shape", 0);
  g.center = 0.5 * (g.lo + g.hi);
  const Vec3 ext = g.hi - g.lo;
  if (sys.dim == 2) {
    g.shape = "rectangle";
    g.W = ext.x();
    g.H = ext.y();
    g.D = 1.0;
  } else if (shape == 1) {
    g.shape = "cylinder";
    Real rad = 0.0;
    for (std::size_t i = 0; i < P.size(); ++i)
      rad = std::max(rad, std::hypot(P.x[i].x() - g.center.x(), P.x[i].y() - g.center.y()) + P.radius[i]);
    g.W = g.D = 2.0 * rad;
    g.H = ext.z();
  } else {
    g.shape = shape == 2 ? "sphere" : "cuboid";
    g.W = ext.x();
    g.D = ext.y();
    g.H = ext.z();
  }
  return g;
}

LabSpecimen load_lab_specimen(const Scenario& sc, const RunOptions& opt) {
  LabSpecimen L;
  const SpecimenSource& src = *sc.specimen;
  L.path = src.file;
  if (!src.genesis.empty()) {
    const Scenario g = load_scenario(src.genesis);
    if (!g.genesis)
      throw InputError(Diagnostic{sc.file, 0, 0, "specimen.genesis", src.genesis, "is not a material-genesis scenario ([material])"});
    if (opt.check_only) {
      try {
        L.planned_grains = genesis_grain_count(*g.genesis, g.dim);
      } catch (const InputError& e) {
        std::vector<Diagnostic> ds = e.diagnostics();
        for (Diagnostic& d : ds)
          if (d.file.empty()) d.file = src.genesis;
        throw InputError(std::move(ds));
      }
      if (g.dim != sc.dim)
        throw InputError(Diagnostic{sc.file, 0, 0, "scenario.dimension", std::to_string(sc.dim),
                                    fmt::format("the specimen's genesis scenario {} is {}D", src.genesis, g.dim)});
      L.made_when_run = true;
      return L;
    }
    // The genesis is part of the test's run: it writes into <out>/genesis, with the test's
    // checkpoint settings, so that a test interrupted while its specimen is made continues there.
    Scenario gs = g;
    gs.checkpoint = sc.checkpoint;
    RunOptions gopt = opt;
    gopt.out_dir = opt.out_dir + "/genesis";
    gopt.write_outputs = true;
    gopt.restart_file.clear();
    gopt.resume = false;
    // A resumed test takes the specimen its first run made (the genesis is deterministic), or
    // continues that genesis from its newest checkpoint when it had not finished.
    const bool resuming = opt.resume || !opt.restart_file.empty();
    const std::string made = gopt.out_dir + "/summary.json";
    bool have = false;
    if (resuming && std::filesystem::exists(made)) {
      std::ifstream in(made);
      L.genesis_summary = json::parse(in, nullptr, false);
      have = !L.genesis_summary.is_discarded() && L.genesis_summary.contains("specimen_file") &&
             std::filesystem::exists(gopt.out_dir + "/" + L.genesis_summary.value("specimen_file", std::string()));
    }
    if (!have) {
      gopt.resume = resuming && !list_checkpoints(gopt.out_dir).empty();
      L.genesis_summary = run_material_genesis(gs, gopt, nullptr);
    }
    L.path = gopt.out_dir + "/" + L.genesis_summary["specimen_file"].get<std::string>();
  }
  json j = read_specimen_json(L.path);
  if (!j.is_object() || !j.contains("meta") || !j["meta"].contains("vessel"))
    throw InputError(Diagnostic{L.path, 0, 0, "", "", "the specimen file does not say which vessel made it (meta.vessel)"});
  const int dim = j.value("dimension", 0);
  if (dim != sc.dim)
    throw InputError(Diagnostic{sc.file, 0, 0, "scenario.dimension", std::to_string(sc.dim), fmt::format("the specimen is {}D", dim)});
  if (!src.carve.shape.empty()) {
    try {
      L.removed = carve_specimen_json(j, src.carve, dim);
    } catch (const InputError& e) {
      std::vector<Diagnostic> ds = e.diagnostics();
      for (Diagnostic& d : ds) d.file = sc.file;
      throw InputError(ds);
    } catch (const std::exception& e) {
      throw InputError(Diagnostic{L.path, 0, 0, "", "", fmt::format("malformed specimen file: {}", e.what())});
    }
  } else if (j["meta"]["vessel"].value("mv_type", 0) == 1) {
    throw InputError(Diagnostic{sc.file, 0, 0, "specimen.carve", "none",
                                "the specimen is a periodic brick: carve the test specimen out of it (specimen.carve)"});
  }
  L.meta = j["meta"];
  L.sys = specimen_from_json(j, L.path);
  L.geom = specimen_geometry(L.sys, L.meta);
  L.sys.neighbor.skin = 0.4 * mean_radius(L.sys);
  return L;
}

nlohmann::json lab_check_summary(const LabSpecimen& spec, const System& sys) {
  nlohmann::json s;
  s["specimen_made_when_run"] = spec.made_when_run;
  s["particles"] = spec.made_when_run ? spec.planned_grains : sys.particles.size();
  if (spec.made_when_run) return s;
  s["walls"] = sys.walls.size();
  std::size_t links = 0;
  visit_interfaces(sys.interfaces, [&](const auto& set) { links = set.size(); });
  s["interfaces"] = links;
  s["grains_removed_by_carving"] = spec.removed;
  s["time_step_s"] = sys.integration.dt;
  s["critical_time_step_s"] = sys.critical_time_step();
  return s;
}

GroupStressSum grain_group_stress_sum(const System& sys, const std::vector<char>& member) {
  const auto& P = sys.particles;
  GroupStressSum g;
  Mat3& sum = g.sum;
  for (std::size_t i = 0; i < P.size(); ++i)
    if (member[i]) g.volume += grain_volume(P.radius[i], sys.dim);
  auto add = [&](std::uint32_t p, const Vec3& xc, const Vec3& f) {
    if (member[p]) sum += (xc - P.x[p]) * f.transpose();
  };
  for (const PairRecord& c : sys.active_pairs()) {
    const Vec3 xj = P.x[c.j] + sys.pair_shift(c.pair);
    const Vec3 d = xj - P.x[c.i];
    const Real dist = d.norm();
    const Vec3 n = d / dist;
    const Real overlap = P.radius[c.i] + P.radius[c.j] - dist;
    const Vec3 xc = P.x[c.i] + (P.radius[c.i] - 0.5 * overlap) * n;
    add(c.j, xc - sys.pair_shift(c.pair), c.force);
    add(c.i, xc, -c.force);
  }
  visit_interfaces(sys.interfaces, [&](const auto& set) {
    for (std::size_t k = 0; k < set.size(); ++k) {
      if (set.state[k].flags & kInterfaceDead) continue;
      const std::uint32_t i = set.links.i[k], j = set.links.j[k];
      const Vec3 shift = sys.interface_shift(k);
      const Vec3 d = P.x[j] + shift - P.x[i];
      const Real dist = d.norm();
      const Vec3 n = d / dist;
      const Real gap = dist - P.radius[i] - P.radius[j];
      const Vec3 xc = P.x[i] + (P.radius[i] + 0.5 * gap) * n;
      add(i, xc, set.f[k]);
      add(j, xc - shift, -set.f[k]);
    }
  });
  for (const WallContacts& wc : sys.wall_contacts())
    for (std::size_t e = 0; e < wc.idx.size(); ++e)
      if (wc.active[e]) add(wc.idx[e], wc.c[e], wc.f[e]);
  return g;
}

Mat3 grain_group_stress(const System& sys, const std::vector<char>& member, Real porosity) {
  const GroupStressSum g = grain_group_stress_sum(sys, member);
  return g.volume > 0 ? Mat3((1.0 - porosity) / g.volume * g.sum) : Mat3(Mat3::Zero());
}

MeasurementRegion make_measurement_region(const System& sys, const Vec3& c, bool cylinder, Real length, Real across_w,
                                          Real across_d) {
  MeasurementRegion m;
  const int dim = sys.dim, ax = dim == 3 ? 2 : 1;
  Region& reg = m.region;
  reg.dim = dim;
  if (dim == 3 && cylinder) {
    reg.cylinder = true;
    reg.center = c;
    reg.radius = 0.5 * across_w;
    reg.lo.z() = c.z() - 0.5 * length;
    reg.hi.z() = c.z() + 0.5 * length;
  } else {
    for (int a = 0; a < dim; ++a) {
      const Real ext = a == ax ? length : a == 0 ? across_w : across_d;
      reg.lo[a] = c[a] - 0.5 * ext;
      reg.hi[a] = c[a] + 0.5 * ext;
    }
    if (dim == 2) {
      reg.lo.z() = -0.5;
      reg.hi.z() = 0.5;
    }
  }
  const auto& P = sys.particles;
  for (std::size_t i = 0; i < P.size(); ++i) {
    if (P.fix[i]) continue;
    const Vec3& x = P.x[i];
    bool in = true;
    if (reg.cylinder) {
      in = std::hypot(x.x() - c.x(), x.y() - c.y()) <= reg.radius && x.z() >= reg.lo.z() && x.z() <= reg.hi.z();
    } else {
      for (int a = 0; a < dim; ++a) in = in && x[a] >= reg.lo[a] && x[a] <= reg.hi[a];
    }
    if (in) m.grains.gid.push_back(P.gid[i]);
  }
  m.porosity = measure_region(reg, sys, sys.contacts_per_particle()).porosity;
  return m;
}

namespace {
Real group_mean(const System& sys, const GrainGroup& g, int axis) {
  Real s = 0.0;
  g.each(sys, [&](std::size_t, std::size_t i) { s += sys.particles.x[i][axis]; });
  return g.empty() ? 0.0 : s / static_cast<Real>(g.size());
}
}  // namespace

GaugePair make_gauges(const System& sys, const Vec3& c, int axis, Real half_band) {
  GaugePair g;
  g.axis = axis;
  const auto& P = sys.particles;
  std::vector<std::pair<Real, Gid>> cand;
  for (std::size_t i = 0; i < P.size(); ++i) {
    if (P.fix[i]) continue;
    bool near = true;
    for (int a = 0; a < sys.dim; ++a)
      if (a != axis && std::abs(P.x[i][a] - c[a]) > half_band) near = false;
    if (near) cand.push_back({P.x[i][axis], P.gid[i]});
  }
  std::sort(cand.begin(), cand.end());
  const std::size_t per_side = std::min<std::size_t>(3, cand.size() / 2);
  for (std::size_t k = 0; k < per_side; ++k) {
    g.minus.gid.push_back(cand[k].second);
    g.plus.gid.push_back(cand[cand.size() - 1 - k].second);
  }
  g.separation0 = group_mean(sys, g.plus, axis) - group_mean(sys, g.minus, axis);
  return g;
}

Real GaugePair::strain(const System& sys) const { return strain(minus.positions(sys), plus.positions(sys)); }

Real GaugePair::strain(const std::vector<Vec3>& x_minus, const std::vector<Vec3>& x_plus) const {
  if (minus.empty() || !(separation0 > 0)) return 0.0;
  auto mean = [&](const std::vector<Vec3>& x) {
    Real s = 0.0;
    for (const Vec3& p : x) s += p[axis];
    return x.empty() ? 0.0 : s / static_cast<Real>(x.size());
  };
  return (mean(x_plus) - mean(x_minus) - separation0) / separation0;
}

Real mean_radius(const System& sys) {
  Real r = 0.0;
  for (Real x : sys.particles.radius) r += x;
  return sys.particles.size() ? r / static_cast<Real>(sys.particles.size()) : 0.0;
}

Real least_squares_slope(const std::vector<Real>& a, const std::vector<Real>& b) {
  Real c0 = 0.0, c1 = 0.0;
  return least_squares_line(a, b, c0, c1) ? c1 : 0.0;
}

void CrackLog::collect(System& sys, Real strain) {
  take(sys, sys.interface_breaks(), strain);
  sys.clear_breaks();
  record();
}

void CrackLog::take(const System& sys, const std::vector<InterfaceBreak>& breaks, Real strain) {
  for (const InterfaceBreak& b : breaks) {
    visit_interfaces(sys.interfaces, [&](const auto& set) {
      using Law = typename std::decay_t<decltype(set)>::LawType;
      const std::uint32_t i = set.links.i[b.entry], j = set.links.j[b.entry];
      const Vec3 xi = sys.particles.x[i], xj = sys.particles.x[j] + sys.interface_shift(b.entry);
      const Vec3 n = (xj - xi).normalized();
      const Real gap = (xj - xi).norm() - sys.particles.radius[i] - sys.particles.radius[j];
      const Vec3 xc = xi + (sys.particles.radius[i] + 0.5 * gap) * n;
      const Vec3 x0 = 0.5 * (sys.particles.x0[i] + sys.particles.x0[j]);
      Real size = std::min(sys.particles.radius[i], sys.particles.radius[j]);
      if constexpr (std::is_same_v<Law, FlatJoint>) size = set.state[b.entry].rbar;
      std::uint8_t law = 0;
      if constexpr (std::is_same_v<Law, ParallelBond>) law = 1;
      if constexpr (std::is_same_v<Law, SoftBond>) law = 2;
      if constexpr (std::is_same_v<Law, FlatJoint>) law = 3;
      const bool tensile = b.mode == kInterfaceBrokeTension;
      Pending p;
      p.step = b.step;
      p.gi = set.links.gi[b.entry];
      p.gj = set.links.gj[b.entry];
      p.element = b.element;
      p.tensile = tensile;
      p.shape = {xc, n, size, static_cast<std::uint8_t>(tensile ? 1 : 2), law, b.time, p.gi, p.gj};
      p.row = fmt::format("{},{:.9g},{:.9g},{:.9g},{:.9g},{:.9g},{:.9g},{:.9g},{},{},{:.6g},{:.6g}\n", b.step, b.time, xc.x(), xc.y(),
                          xc.z(), x0.x(), x0.y(), x0.z(), Law::kName, tensile ? "tensile" : "shear", size, strain);
      pending_.push_back(std::move(p));
    });
  }
}

void CrackLog::record() {
  std::stable_sort(pending_.begin(), pending_.end(), [](const Pending& a, const Pending& b) { return a.key() < b.key(); });
  for (Pending& p : pending_) {
    (p.tensile ? tensile_ : shear_)++;
    shapes_.push_back(p.shape);
    rows_ += p.row;
  }
  pending_.clear();
}

void quasi_static_check(json& s, const System& sys, Real e_rate, Real length, Real modulus, Real volume, const char* rate_key) {
  Real mass = 0.0;
  for (Real m : sys.particles.mass) mass += m;
  const Real rho = volume > 0 ? mass / volume : 0.0;
  if (!(modulus > 0) || !(rho > 0)) return;
  const Real per_transit = e_rate * length / std::sqrt(modulus / rho);
  s["strain_per_wave_transit"] = per_transit;
  if (per_transit > 1e-4)
    std::fprintf(stderr, "grainlab: warning: the strain rate %.3g/s applies %.2g of strain per wave transit (> 1e-4): "
                         "the test may not be quasi-static; lower %s\n",
                 e_rate, per_transit, rate_key);
}

Real pair_law_modulus(const System& sys) {
  if (const auto* lin = std::get_if<PairInteraction<LinearContact>>(&sys.pair_model)) return lin->params.at(0, 0).emod;
  return 0.0;
}

json lab_summary(const Scenario& sc, const LabSpecimen& spec, const char* model, const std::string& test) {
  json s = summary_header(sc, spec.sys.dim);
  s["model"] = model;
  s["material"] = spec.meta.value("material", "");
  s["material_type"] = spec.meta.value("material_type", "");
  s["test"] = test;
  s["particles"] = spec.sys.particles.size();
  s["specimen_shape"] = spec.geom.shape;
  s["specimen_carved"] = spec.geom.carved;
  if (spec.geom.carved) s["carving_removed_grains"] = spec.removed;
  // Resolution: grains across the specimen's narrowest width. Below kResolvedGrainsAcross the
  // properties of the bonded materials measured here still move by more than 5% as the grains get
  // smaller (docs/calibration.md, "Resolution"): the test says so.
  const Real across = grains_across(spec);
  s["grains_across"] = across;
  const Real resolved = kResolvedGrainsAcross[spec.sys.dim == 2 ? 0 : 1];
  if (across > 0 && across < resolved) {
    s["resolution_note"] = fmt::format("{:.0f} grains across the specimen: coarser than the {:.0f} at which its strengths and moduli "
                                       "are within about 5% of their converged values (docs/calibration.md, Resolution)",
                                       across, resolved);
    std::fprintf(stderr, "grainlab: note: %s: %s\n", sc.name.c_str(), s["resolution_note"].get<std::string>().c_str());
  }
  return s;
}

Real grains_across(const LabSpecimen& spec) {
  const SpecimenGeometry& g = spec.geom;
  const Real d = 2.0 * mean_radius(spec.sys);
  if (!(d > 0)) return 0.0;
  const Real width = g.shape == "cuboid" ? std::min(g.W, g.D) : g.W;
  return width / d;
}

json finish_lab_test(json s, LabSpecimen& spec, RunOutputs& out, const CrackLog& cracks, const PeakTracker& peak, const Scenario& sc,
                     const RunOptions& opt, const std::string& stop, double loop_s, std::int64_t loop_steps,
                     std::chrono::steady_clock::time_point t_begin, System* final_state) {
  System& sys = spec.sys;
  s["cracks_tensile"] = cracks.tensile();
  s["cracks_shear"] = cracks.shear();
  s["cracks_tensile_at_peak"] = peak.tensile;
  s["cracks_shear_at_peak"] = peak.shear;
  s["stop_reason"] = stop;
  s["steps"] = sys.step;
  s["time_step"] = sys.integration.dt;
  if (opt.comm && opt.comm->size() > 1) s["ranks"] = opt.comm->size();
  if (!spec.genesis_summary.is_null())
    s["genesis"] = {{"grains", spec.genesis_summary["grains"]},
                    {"porosity", spec.genesis_summary["porosity"]},
                    {"bond_coordination_number", spec.genesis_summary["bond_coordination_number"]},
                    {"genesis_time_s", spec.genesis_summary["genesis_time_s"]}};
  add_timing(s, loop_s, loop_steps, sys.particles.size(), t_begin);
  if (opt.write_outputs) {
    out.snapshot(sys, cracks.shapes());
    write_cracks_vtu(opt.out_dir + "/snapshots/cracks.vtu", sys.dim, cracks.shapes(), &sys);
    s["crack_file"] = "snapshots/cracks.vtu";
  }
  out.finish(s, sc);
  if (final_state) *final_state = std::move(sys);
  return s;
}

}  // namespace grainlab
