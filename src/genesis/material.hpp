#pragma once
// Material genesis (seed 000, "Material-Genesis Procedure"; docs/genesis/material_genesis.md):
// a grain cloud in a material vessel, packed to the material pressure P_m (packing phase), then
// bonded with no locked-in forces and taken out of the vessel (finalization phase).
#include <cstdint>
#include <functional>
#include <string>

#include "genesis/material_spec.hpp"
#include "measure/regions.hpp"
#include "physics/system.hpp"

namespace grainlab {

// One sample of the packing progress.
struct GenesisSample {
  std::string phase;       // "rearrange", "contract", "scale", "finalize"
  Real pressure = 0.0;     // P (Pa): wall-based (physical vessel) or box virial (periodic)
  Real ratio = 0.0;        // equilibrium (mean-force) ratio
  Vec3 size = Vec3::Zero();  // current vessel size {W, D, H} (3D) or {W, H, -} (2D) (m)
  Real scale = 1.0;        // grain-size multiplier relative to the cloud (grain scaling)
};

// The packing's loop state beyond the system: its phase and counters (checkpoints store it).
struct GenesisLoop {
  enum Phase : std::int32_t { kGrow = 0, kSettle = 1, kContract = 2, kScale = 3, kPacked = 4 };
  std::int32_t phase = kGrow;
  std::int64_t steps = 0;          // packing steps so far
  std::int64_t k = 0;              // steps of the current phase (grow, settle, contract) or equilibration (scale)
  Real scale = 1.0;                // current radius / final cloud radius
  Real grown = 0.0;                // radius growth since the last neighbour build (grow)
  Vec3 affine = Vec3::Zero();      // the periodic servo's affine stiffness (contract)
  bool done = false;               // contraction reached P_m at equilibrium
  std::int32_t it = 0;             // grain-scaling iteration
  std::int32_t scaling_iterations = 0;
  Real prev_eps = 0.0, prev_P = 0.0;  // the last radius change and the pressure before it (scale)
  bool have_prev = false;
  bool packed = false;
};
template <class Ar>
void archive(Ar& ar, GenesisLoop& L) {
  ar(L.phase, L.steps, L.k, L.scale, L.grown, L.affine, L.done, L.it, L.scaling_iterations, L.prev_eps, L.prev_P,
     L.have_prev, L.packed);
  if constexpr (Ar::kLoading)
    if (L.phase < GenesisLoop::kGrow || L.phase > GenesisLoop::kPacked) ar.fail("a genesis phase this grainlab does not know");
}

// Checkpoints of a genesis (lab/genesis_run.cpp implements them with RunCheckpoints).
class GenesisControl {
 public:
  virtual ~GenesisControl() = default;
  // A resumed genesis: replaces the system made from the specification by the checkpoint's and
  // restores the loop state; returns false for a new run.
  virtual bool restore(System& sys, GenesisLoop& loop) = 0;
  // After each history sample of packing, at a point where the loop may stop and continue.
  virtual void sampled(const System& sys, const GenesisLoop& loop) = 0;
  // At the end of packing, before finalization (phase kPacked).
  virtual void packed(const System& sys, const GenesisLoop& loop) = 0;
};

struct GenesisResult {
  System system;
  Region measure;                   // the measurement region (inset in the vessel)
  Real packing_pressure = 0.0;      // P at the end of packing (Pa)
  Vec3 packing_stress = Vec3::Zero();  // per-axis vessel stress at the end of packing, compression positive (Pa)
  Real mean_contact_force = 0.0;    // mean grain-grain contact force at the end of packing (N)
  Real max_force_after = 0.0;       // largest contact or bond force after finalization (N)
  Real residual_force_ratio = 0.0;  // max_force_after / mean_contact_force
  bool packed = false;              // P within eps_P of P_m and the ratio below its limit
  std::int64_t packing_steps = 0;
  int scaling_iterations = 0;
  Real grain_density = 0.0;         // rho_g (kg/m^3)
  Vec3 vessel_size = Vec3::Zero();  // vessel size at the end of packing (m)
};

// Makes the material. `sample` is called every `sample_every` steps of packing (and once at the
// end of each phase). Throws InputError for a specification that cannot be made (a cloud that
// does not fit), RunError for a run that fails. With `control`, the packing writes and continues
// checkpoints: a continued genesis takes the same steps bit for bit as an uninterrupted one.
GenesisResult make_material(const GenesisSpec& spec, int dim, std::int64_t sample_every,
                            const std::function<void(const GenesisSample&, const System&)>& sample,
                            GenesisControl* control = nullptr);

// Finalization's bonding step: installs the material's interface law at every grain-grain pair of
// the neighbour list whose surface gap is at most g_i, with the reference gap at the current gap
// (no force) and strengths drawn from the material's distributions (seeded by `seed`). Returns
// the number of interfaces. The neighbour skin must be at least g_i.
std::size_t install_interfaces(System& sys, const MaterialSpec& m, std::uint64_t seed);

// Flat-jointed microstructure validity: the number of pairs of faces of the same grain that
// overlap (their angular extents, seen from the grain's centre, intersect). 0 is a valid
// microstructure. shrink_overlapping_faces reduces the radii of the offending interfaces until
// none overlap (radius-multiplier code 1).
// The genesis peak of memory per grain (bytes): measured from the peak RSS of genesis runs of
// 280-7400 grains (slope 4.5 kB per grain in 2D, 5.5 kB in 3D, contact-bonded), with a margin;
// flat joints carry their elements too.
double genesis_bytes_per_grain(MaterialType t);
// The number of grains the cloud will have, drawn as the genesis draws them; InputError when they
// would not fit in this machine's memory.
std::size_t genesis_grain_count(const GenesisSpec& spec, int dim);

std::size_t flat_joint_face_overlaps(const System& sys);
void shrink_overlapping_faces(System& sys);

// The measurement region of a vessel of the given current size, centred on the origin.
Region vessel_measure_region(const VesselSpec& v, const Vec3& size, int dim);

}  // namespace grainlab
