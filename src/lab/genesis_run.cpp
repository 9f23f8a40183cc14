#include "lab/genesis_run.hpp"

#include <fmt/format.h>

#include <chrono>
#include <cstdio>
#include <unistd.h>

#include "analysis/microstructure.hpp"
#include "genesis/material.hpp"
#include "io/specimen.hpp"
#include "lab/checkpointing.hpp"
#include "lab/outputs.hpp"

namespace grainlab {

namespace {

Real vessel_min_dimension(const VesselSpec& v, const Vec3& size, int dim) {
  if (dim == 2) return std::min(size.x(), size.y());
  if (v.shape == 2) return size.x();
  if (v.shape == 1) return std::min(size.x(), size.z());
  return std::min({size.x(), size.y(), size.z()});
}

Real vessel_volume_of(const VesselSpec& v, const Vec3& s, int dim) {
  if (dim == 2) return s.x() * s.y();
  if (v.shape == 1) return 0.25 * kPi * s.x() * s.x() * s.z();
  if (v.shape == 2) return kPi / 6.0 * s.x() * s.x() * s.x();
  return s.x() * s.y() * s.z();
}

nlohmann::json micro_json(const MicroStructure& ms) {
  nlohmann::json gsd = nlohmann::json::array();
  for (const GsdBin& b : ms.gsd) gsd.push_back({{"diameter", b.diameter}, {"percent_passing", b.percent_passing}});
  return {{"grains", ms.grains},
          {"d_avg", ms.d_avg},
          {"d_50", ms.d_50},
          {"vessel_resolution_avg", ms.phi_v_avg},
          {"vessel_resolution_50", ms.phi_v_50},
          {"porosity", ms.porosity},
          {"wall_porosity", ms.wall_porosity},
          {"overlap_ratio", {{"max", ms.overlap_max}, {"min", ms.overlap_min}, {"avg", ms.overlap_avg}}},
          {"overlapping_pairs", ms.overlapping_pairs},
          {"linear_contacts", {{"all", ms.linear_contacts}, {"grain_grain", ms.linear_grain_grain}, {"grain_wall", ms.linear_grain_wall}}},
          {"bond_coordination_number", ms.bond_coordination_number},
          {"bonds", {{"contact_bond", ms.contact_bonds}, {"parallel_bond", ms.parallel_bonds}, {"soft_bond", ms.soft_bonds},
                     {"flat_joint", ms.flat_joint_bonds}}},
          {"flat_joint", {{"contacts", ms.flat_joint_contacts}, {"elements", ms.flat_joint_elements}, {"bonds", ms.flat_joint_bonds},
                          {"types", {{"bonded", ms.flat_joint_types[0]}, {"gapped", ms.flat_joint_types[1]}, {"slit", ms.flat_joint_types[2]}}},
                          {"face_overlaps", ms.flat_joint_face_overlaps}, {"valid", ms.flat_joint_face_overlaps == 0},
                          {"radius_min", ms.flat_joint_rbar_min}, {"radius_max", ms.flat_joint_rbar_max}}},
          {"gsd", gsd}};
}

// The listing of seed 000's mpListMicroStrucProps.
void print_listing(const std::string& name, const MicroStructure& ms) {
  std::printf("## Material Microstructural Properties of %s [# is \"number of\"]:\n", name.c_str());
  std::printf("  Grain Size and Packing Information:\n");
  std::printf("    grains (# grains): %zu\n", ms.grains);
  std::printf("    d_avg (average grain diameter): %.6g\n", ms.d_avg);
  std::printf("    d_50 (median grain diameter): %.6g\n", ms.d_50);
  std::printf("    vessel resolution w.r.t. d_avg, d_50: %.6g, %.6g\n", ms.phi_v_avg, ms.phi_v_50);
  std::printf("    porosity (measurement-based): %.6g\n", ms.porosity);
  std::printf("    overlap ratios {max, min, avg}: {%.6g, %.6g, %.6g}\n", ms.overlap_max, ms.overlap_min, ms.overlap_avg);
  std::printf("  Contact Information:\n");
  std::printf("    # active linear-based contacts: %zu (grain-grain %zu, grain-wall %zu)\n", ms.linear_contacts,
              ms.linear_grain_grain, ms.linear_grain_wall);
  std::printf("  Bonded-Material Information:\n");
  std::printf("    bond coordination number: %.6g\n", ms.bond_coordination_number);
  std::printf("    # contact-bonded bonds: %zu\n    # parallel-bonded bonds: %zu\n    # soft-bonded bonds: %zu\n",
              ms.contact_bonds, ms.parallel_bonds, ms.soft_bonds);
  std::printf("    # flat-jointed contacts: %zu\n    # flat-jointed elements: %zu\n    # flat-jointed bonds: %zu\n",
              ms.flat_joint_contacts, ms.flat_joint_elements, ms.flat_joint_bonds);
  if (ms.flat_joint_contacts)
    std::printf("    flat-jointed interfaces {bonded, gapped, slit}: {%zu, %zu, %zu}; overlapping faces: %zu (%s)\n",
                ms.flat_joint_types[0], ms.flat_joint_types[1], ms.flat_joint_types[2], ms.flat_joint_face_overlaps,
                ms.flat_joint_face_overlaps ? "invalid" : "valid");
}

// The packing's checkpoints (docs/checkpoints.md): the system and GenesisLoop at history samples,
// the packed state before finalization with [checkpoint] at_end.
class GenesisCheckpoints final : public GenesisControl {
 public:
  GenesisCheckpoints(RunCheckpoints& ck, RunOutputs& out) : ck_(ck), out_(out) {}
  bool restore(System& sys, GenesisLoop& loop) override {
    if (!ck_.resuming()) return false;
    ck_.restore(sys, loop);
    return true;
  }
  void sampled(const System& sys, const GenesisLoop& loop) override {
    GenesisLoop copy = loop;
    ck_.sample(sys, out_, copy);
  }
  void packed(const System& sys, const GenesisLoop& loop) override {
    GenesisLoop copy = loop;
    ck_.finish(sys, out_, copy);
  }

 private:
  RunCheckpoints& ck_;
  RunOutputs& out_;
};

}  // namespace

nlohmann::json run_material_genesis(const Scenario& sc, const RunOptions& opt, System* final_state) {
  const auto t_begin = std::chrono::steady_clock::now();
  GenesisSpec spec = *sc.genesis;
  spec.safety = sc.safety;
  const int dim = sc.dim;
  RunCheckpoints ck(sc, opt, "genesis");
  RunOutputs out(opt.out_dir, opt.write_outputs, sc.snapshots, ck.outputs_state(), sc.snapshot_bonds);
  out.history_header({"step", "time", "phase", "pressure", "ratio", "size_x", "size_y", "size_z", "grain_scale"});
  const bool progress = sc.progress == "on" || (sc.progress == "auto" && ::isatty(2));
  auto sample = [&](const GenesisSample& g, const System& sys) {
    out.history_row(fmt::format("{},{:.9g},{},{:.9g},{:.6g},{:.9g},{:.9g},{:.9g},{:.9g}", sys.step, sys.time, g.phase, g.pressure,
                                g.ratio, g.size.x(), g.size.y(), g.size.z(), g.scale));
    if (progress)
      std::fprintf(stderr, "\r[grainlab] genesis %-10s step %lld  P = %.4g Pa (target %.4g)  ratio %.3g      ", g.phase.c_str(),
                   static_cast<long long>(sys.step), g.pressure, spec.packing.Pm, g.ratio);
  };
  const auto t_loop = std::chrono::steady_clock::now();
  GenesisCheckpoints control(ck, out);
  ck.accept_stop_requests();
  GenesisResult r = make_material(spec, dim, sc.history_every, sample, &control);
  const double loop_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_loop).count();
  if (progress) std::fprintf(stderr, "\n");
  System& sys = r.system;

  // Vessel resolution with respect to the vessel as specified (seed 000's listing: 170 mm / 17 mm
  // = 10.0 for AG_Linear, whose walls contracted to 152 mm); porosities in the vessel as it is.
  const Vec3 nominal = dim == 2 ? Vec3(spec.vessel.W, spec.vessel.H, 1.0)
                                : Vec3(spec.vessel.W, spec.vessel.shape == 0 ? spec.vessel.D : spec.vessel.W, spec.vessel.H);
  const MicroStructure ms = measure_microstructure(sys, r.measure, vessel_min_dimension(spec.vessel, nominal, dim),
                                                   vessel_volume_of(spec.vessel, r.vessel_size, dim));
  nlohmann::json s = summary_header(sc, dim);
  s["model"] = "material_genesis";
  s["material"] = spec.material.name;
  s["material_type"] = material_type_name(spec.material.type);
  s["particles"] = ms.grains;
  s["grains"] = ms.grains;
  s["porosity"] = ms.porosity;
  s["bond_coordination_number"] = ms.bond_coordination_number;
  s["bonds"] = {{"contact_bond", ms.contact_bonds}, {"parallel_bond", ms.parallel_bonds}, {"soft_bond", ms.soft_bonds},
                {"flat_joint", ms.flat_joint_bonds}};
  s["residual_force_ratio"] = r.residual_force_ratio;
  if (spec.material.type == MaterialType::FlatJointed) {
    // Figure 12's three microstructures: 1 faces overlap (invalid); 2 valid with every interface at
    // lambda_rho min(R_1, R_2); 3 valid with the offending interfaces' radii reduced (code 1).
    const int type = ms.flat_joint_face_overlaps > 0 ? 1 : spec.material.fj_rmul_code == 1 ? 3 : 2;
    s["flat_joint_microstructure_type"] = type;
    if (type == 1)
      std::fprintf(stderr, "grainlab: warning: invalid flat-jointed microstructure: %zu pairs of grain faces overlap; lower "
                           "material.fjm_rmulVal or set material.fjm_rmulCode = 1\n",
                   ms.flat_joint_face_overlaps);
  }
  s["microstructure"] = micro_json(ms);
  s["packing"] = {{"procedure", spec.packing.proc == 0 ? "boundary contraction" : "grain scaling"},
                  {"target_pressure", spec.packing.Pm},
                  {"pressure", r.packing_pressure},
                  {"pressure_error", (r.packing_pressure - spec.packing.Pm) / spec.packing.Pm},
                  {"axis_stress", {r.packing_stress.x(), r.packing_stress.y(), r.packing_stress.z()}},
                  {"packed", r.packed},
                  {"steps", r.packing_steps},
                  {"grain_scaling_iterations", r.scaling_iterations},
                  {"mean_contact_force", r.mean_contact_force},
                  {"vessel_size", {r.vessel_size.x(), r.vessel_size.y(), r.vessel_size.z()}}};
  s["grain_density"] = r.grain_density;
  s["max_force_after_finalization"] = r.max_force_after;
  s["vessel_kept"] = !sys.walls.empty();
  s["time_step"] = sys.integration.dt;
  s["steps"] = r.packing_steps;
  s["stop_reason"] = r.packed ? "packed at the material pressure, then finalized" : "packing step limit, then finalized";
  const std::int64_t resumed_from = ck.resuming() ? ck.resume_point().header.step : 0;
  if (ck.resuming()) s["resumed_from_step"] = resumed_from;
  add_timing(s, loop_s, r.packing_steps - resumed_from, ms.grains, t_begin);
  s["genesis_time_s"] = loop_s;
  if (opt.write_outputs) {
    out.snapshot(sys);
    const std::string file = spec.material.name_sav + ".specimen.json";
    const VesselSpec& v = spec.vessel;
    write_specimen(opt.out_dir + "/" + file, sys,
                   {{"material", spec.material.name}, {"material_type", material_type_name(spec.material.type)},
                    {"scenario", sc.name}, {"grainlab_version", s["grainlab_version"]},
                    {"vessel", {{"mv_type", v.type}, {"mv_shape", v.shape}, {"mv_H", v.H}, {"mv_W", v.W}, {"mv_D", v.D},
                                {"mv_emod", v.emod}, {"mv_insetLFac", v.inset_l}, {"mv_insetDFac", v.inset_d},
                                {"size", {r.vessel_size.x(), r.vessel_size.y(), r.vessel_size.z()}}}},
                    {"packing_pressure", r.packing_pressure}});
    s["specimen_file"] = file;
  }
  print_listing(spec.material.name, ms);
  if (!r.packed)
    std::fprintf(stderr, "grainlab: warning: packing stopped at the step limit with P = %.6g Pa (target %.6g Pa, tolerance %g); "
                         "raise packing.pk_stepLimit\n",
                 r.packing_pressure, spec.packing.Pm, spec.packing.PTol);
  out.finish(s, sc);
  if (final_state) *final_state = std::move(sys);
  return s;
}

}  // namespace grainlab
