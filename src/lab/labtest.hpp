#pragma once
// What the lab tests of seed 000 share (docs/lab/specimens.md): the specimen (loaded, or made by
// its genesis scenario, optionally carved out of the block), its geometry, the measurement-based
// stress of a group of grains, the crack log (breaks.csv rows, crack shapes, counts by
// failure mode) and the least-squares slope used for moduli.
#include <nlohmann/json.hpp>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <string>
#include <tuple>
#include <vector>

#include "io/scenario.hpp"
#include "io/vtu.hpp"
#include "measure/regions.hpp"
#include "lab/outputs.hpp"
#include "lab/runner.hpp"
#include "physics/system.hpp"

namespace grainlab {

// The specimen's shape and nominal size: a vessel-made specimen's from its grain extents (its
// faces are flush with the vessel walls after smoothing); a carved one's from the carving shape.
struct SpecimenGeometry {
  std::string shape;  // "cuboid", "cylinder" (axis z), "sphere", "rectangle", "disk"
  Vec3 center = Vec3::Zero();
  Real H = 0.0, W = 0.0, D = 0.0;  // height (z in 3D, y in 2D), width (x; diameter), depth (y; 2D: 1)
  bool carved = false;
  Vec3 lo = Vec3::Zero(), hi = Vec3::Zero();  // grain extents (centre +- radius)
};

struct LabSpecimen {
  System sys;
  nlohmann::json meta;             // the specimen file's meta (vessel, material, ...), "carved" added
  nlohmann::json genesis_summary;  // null unless the genesis ran now
  SpecimenGeometry geom;
  std::string path;                // the specimen file read
  std::size_t removed = 0;         // grains removed by carving
  // RunOptions::check_only with a genesis source: the genesis scenario was validated, and the
  // specimen it would make (of `planned_grains`) was not made.
  bool made_when_run = false;
  std::size_t planned_grains = 0;
};

// The specimen's narrowest width (a cylinder's or disk's diameter) over its mean grain diameter,
// and the resolution (2D, 3D) at which the bonded materials' measured properties come within
// about 5% of their converged values (docs/calibration.md, "Resolution").
Real grains_across(const LabSpecimen& spec);
inline constexpr Real kResolvedGrainsAcross[2] = {40.0, 20.0};

// What `grainlab check` reports of a lab test set up for its first step (RunOptions::check_only).
nlohmann::json lab_check_summary(const LabSpecimen& spec, const System& sys);

// Reads (or makes, then reads) the specimen of `sc.specimen`, carves it, and sets the neighbour
// skin (0.2 mean diameters). Throws InputError naming the scenario's key for a carving shape that
// does not fit the block, and the specimen file for a bad file.
LabSpecimen load_lab_specimen(const Scenario& sc, const RunOptions& opt);

// Carves a specimen file's JSON in place: keeps the grains whose centres lie inside `c` (centred
// at c.center or at the centre of the grains' extents), the interfaces and saved contacts between
// kept grains (not those through a periodic boundary), no walls, and a non-periodic box. Returns
// the number of grains removed.
std::size_t carve_specimen_json(nlohmann::json& j, const CarveSpec& c, int dim);

SpecimenGeometry specimen_geometry(const System& sys, const nlohmann::json& meta);

// Measurement-based stress (tension positive) of the grains flagged in `member`:
// sigma = (1 - n) / (sum of their volumes) x sum over them and their contacts of
// (x_c - x_p) (x) F_c, F_c the force on the grain at the contact point x_c, n the region's
// porosity (seed 000, Table 8: PFC's measurement stress).
Mat3 grain_group_stress(const System& sys, const std::vector<char>& member, Real porosity);
// Its parts: the sum over the flagged grains (of a decomposed part, only its own grains may be
// flagged: each contact then counts once, on the rank of the grain it acts on), and their volume.
struct GroupStressSum {
  Mat3 sum = Mat3::Zero();
  Real volume = 0.0;
};
GroupStressSum grain_group_stress_sum(const System& sys, const std::vector<char>& member);

// A group of grains named by global id: the system re-sorts its particles (Morton order every
// few neighbour builds), so a local index does not stay with its grain.
struct GrainGroup {
  std::vector<Gid> gid;
  std::size_t size() const { return gid.size(); }
  bool empty() const { return gid.empty(); }
  // The grains' current indices, in the group's order.
  template <class F>
  void each(const System& sys, F&& f) const {
    const auto& ix = sys.index_of_gid();
    for (std::size_t k = 0; k < gid.size(); ++k) f(k, static_cast<std::size_t>(ix[gid[k]]));
  }
  // Flags by current index of the grains the system owns (a decomposed part holds some of the
  // group, some as ghosts; a whole system, all of it).
  std::vector<char> own_flags(const System& sys) const {
    std::vector<char> m(sys.particles.size(), 0);
    const auto& ix = sys.index_of_gid();
    for (Gid g : gid)
      if (g < ix.size() && ix[g] != 0xffffffffu && !(sys.particles.fix[ix[g]] & kGhostParticle)) m[ix[g]] = 1;
    return m;
  }
  // Flags by current index.
  std::vector<char> flags(const System& sys) const {
    std::vector<char> m(sys.particles.size(), 0);
    each(sys, [&](std::size_t, std::size_t i) { m[i] = 1; });
    return m;
  }
  std::vector<Vec3> positions(const System& sys) const {
    std::vector<Vec3> x(gid.size());
    each(sys, [&](std::size_t k, std::size_t i) { x[k] = sys.particles.x[i]; });
    return x;
  }
};

// A measurement region (seed 000, Table 8): a cylinder (3D, axis z) of diameter `across_w` or a
// box of `across_w` (x) by `across_d` (y, 3D) about `center`, `length` long along the axial
// direction (z in 3D, y in 2D); its grains are those free grains (no fixity) whose centres lie
// inside at the time it is made, and its porosity is measured then.
struct MeasurementRegion {
  Region region;
  GrainGroup grains;
  Real porosity = 0.0;
};
MeasurementRegion make_measurement_region(const System& sys, const Vec3& center, bool cylinder, Real length, Real across_w,
                                          Real across_d);

// Gauge grains (seed 000, Table 8: gauge-based strain): along axis k, the three free grains
// nearest each end of the specimen among those within a quarter of its width of the line
// through the centre along k; the gauge strain is the change of the two groups' mean separation
// over its value when the gauges were made (tension positive).
struct GaugePair {
  int axis = 0;
  GrainGroup minus, plus;
  Real separation0 = 0.0;
  Real strain(const System& sys) const;
  // The same from the groups' positions (in their order).
  Real strain(const std::vector<Vec3>& x_minus, const std::vector<Vec3>& x_plus) const;
};
GaugePair make_gauges(const System& sys, const Vec3& center, int axis, Real half_band);


Real mean_radius(const System& sys);

// Least-squares slope of b against a (0 for fewer than 2 points or no spread).
Real least_squares_slope(const std::vector<Real>& a, const std::vector<Real>& b);

// Every interface break becomes a crack: counts by mode, breaks.csv rows (flushed at each history
// sample), and the crack shapes of snapshots/cracks.vtu. The breaks of one step are recorded in
// (lower gid, higher gid, element) order, whichever rank of a decomposed run took them.
class CrackLog {
 public:
  // A break taken but not yet recorded (a decomposed run's, until its ranks' are gathered).
  struct Pending {
    std::int64_t step = 0;
    Gid gi = 0, gj = 0;
    int element = 0;
    bool tensile = false;
    CrackShape shape{};
    std::string row;
    auto key() const { return std::make_tuple(step, gi, gj, element); }
  };
  // Takes the breaks of the last step(s) from sys (and clears them); `strain` goes in the row.
  void collect(System& sys, Real strain);
  // Takes `breaks` (entries of sys.interfaces) as pending: record() records them.
  void take(const System& sys, const std::vector<InterfaceBreak>& breaks, Real strain);
  std::vector<Pending>& pending() { return pending_; }
  // Records the pending breaks in key order.
  void record();
  std::string take_rows() { return std::move(rows_); }
  std::size_t tensile() const { return tensile_; }
  std::size_t shear() const { return shear_; }
  std::size_t total() const { return tensile_ + shear_; }
  // A decomposed run's ranks other than 0 hold rank 0's counts, and no rows or shapes.
  void set_counts(std::size_t tensile, std::size_t shear) {
    tensile_ = tensile;
    shear_ = shear;
  }
  const std::vector<CrackShape>& shapes() const { return shapes_; }
  template <class Ar>
  void archive_fields(Ar& ar) {
    ar(tensile_, shear_, rows_, shapes_);
  }

 private:
  std::size_t tensile_ = 0, shear_ = 0;
  std::string rows_;
  std::vector<CrackShape> shapes_;
  std::vector<Pending> pending_;
};

// Checkpoint fields of the lab-test helpers (core/archive.hpp, docs/checkpoints.md).
template <class Ar>
void archive(Ar& ar, Region& r) {
  ar(r.name, r.sphere, r.cylinder, r.lo, r.hi, r.center, r.radius, r.dim);
}
template <class Ar>
void archive(Ar& ar, GrainGroup& g) {
  ar(g.gid);
}
template <class Ar>
void archive(Ar& ar, MeasurementRegion& m) {
  ar(m.region, m.grains, m.porosity);
}
template <class Ar>
void archive(Ar& ar, GaugePair& g) {
  ar(g.axis, g.minus, g.plus, g.separation0);
}
template <class Ar>
void archive(Ar& ar, CrackLog& c) {
  c.archive_fields(ar);
}


// The loading starts smoothly: a half-cosine ramp of the platen (grip) speed over the first
// kLoadRampSteps steps, so that the start sends no stress wave a first peak could be taken for.
inline constexpr std::int64_t kLoadRampSteps = 2000;
inline Real load_ramp(std::int64_t k) {
  return k < kLoadRampSteps ? 0.5 * (1.0 - std::cos(kPi * static_cast<Real>(k) / kLoadRampSteps)) : 1.0;
}

// Multi-stage loading (loadCode = 1): strain increments, positive loading, negative unloading.
struct LoadStages {
  std::vector<Real> stages;
  std::size_t stage = 0;
  Real stage_start = 0.0;
  bool active() const { return !stages.empty(); }
  int direction() const { return stages.empty() || stages[stage] >= 0 ? 1 : -1; }
  // Called at each sample with the current strain: true when the last stage has ended.
  bool done_at(Real strain) {
    if (stages.empty() || std::abs(strain - stage_start) < std::abs(stages[stage])) return false;
    stage_start = strain;
    return ++stage == stages.size();
  }
};
template <class Ar>
void archive(Ar& ar, LoadStages& s) {
  ar(s.stages, s.stage, s.stage_start);
  if constexpr (Ar::kLoading)
    if (s.stage > s.stages.size()) ar.fail("a load stage beyond the last");
}

// Quasi-static check: the strain applied while a compression wave (speed sqrt(E/rho)) crosses the
// length L; above 1e-4 a warning. Records strain_per_wave_transit in s.
void quasi_static_check(nlohmann::json& s, const System& sys, Real e_rate, Real length, Real modulus, Real volume,
                        const char* rate_key);

// The effective modulus E* of the specimen's linear contacts (its later contacts), 0 if none.
Real pair_law_modulus(const System& sys);

// The peak of a test's headline quantity over the history samples, with the crack counts then.
struct PeakTracker {
  Real value = 0.0, strain = 0.0;
  std::size_t sample = 0;
  std::size_t tensile = 0, shear = 0;  // cracks at the peak
  // Offers one sample; true when it is the new peak.
  bool offer(Real v, Real at_strain, std::size_t at_sample, const CrackLog& cracks) {
    if (!(v > value)) return false;
    value = v;
    strain = at_strain;
    sample = at_sample;
    tensile = cracks.tensile();
    shear = cracks.shear();
    return true;
  }
  // The crack-initiation sample: the first, up to the peak, whose crack count (counts[r]) has
  // reached 1% of the count at the peak (at least one crack); counts.size() if none.
  std::size_t crack_initiation(const std::vector<std::size_t>& counts) const {
    const std::size_t threshold = std::max<std::size_t>(1, (tensile + shear + 99) / 100);
    for (std::size_t r = 0; r <= sample && r < counts.size(); ++r)
      if (counts[r] >= threshold) return r;
    return counts.size();
  }
};

// The summary keys every lab test starts with.
nlohmann::json lab_summary(const Scenario& sc, const LabSpecimen& spec, const char* model, const std::string& test);

// What every lab test ends with: crack counts (total and at the peak), stop reason, steps, the
// genesis summary, timing, the final snapshot and cracks.vtu, summary.json; the final state is
// handed back if asked for.
nlohmann::json finish_lab_test(nlohmann::json s, LabSpecimen& spec, RunOutputs& out, const CrackLog& cracks, const PeakTracker& peak,
                               const Scenario& sc, const RunOptions& opt, const std::string& stop, double loop_s, std::int64_t loop_steps,
                               std::chrono::steady_clock::time_point t_begin, System* final_state);

}  // namespace grainlab
