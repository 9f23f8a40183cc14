#pragma once
// A parsed, validated scenario: plain data with every default filled in (from the schema). The
// parser collects every problem before it gives up, and reports them all in one InputError.
#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "core/types.hpp"
#include "genesis/material_spec.hpp"
#include "model/box.hpp"
#include "model/walls.hpp"
#include "physics/contact_linear.hpp"

namespace grainlab {

struct ParticleSpec {
  Vec3 position = Vec3::Zero();
  Real radius = 0.0;
  Vec3 velocity = Vec3::Zero();
  Vec3 angular_velocity = Vec3::Zero();
  bool fix_velocity = false;
  bool fix_spin = false;
};

struct CloudSpec {
  std::int64_t count = 0;
  Real diameter_lo = 0.0, diameter_up = 0.0, diameter_mult = 1.0;
  std::string distribution = "uniform";
  Vec3 region_lo = Vec3::Zero(), region_hi = Vec3::Zero();
  Real velocity_sd = 0.0;
  std::int64_t attempts = 1000;
};

struct LatticeSpec {
  std::string kind;
  std::array<int, 3> counts{1, 1, 1};
  Real spacing = 0.0, radius = 0.0, jitter = 0.0, velocity_sd = 0.0;
  Vec3 origin = Vec3::Zero();
};

struct MeasureSpec {
  std::string name;
  std::string shape;  // "box" | "sphere"
  Vec3 lo = Vec3::Zero(), hi = Vec3::Zero(), center = Vec3::Zero();
  Real radius = 0.0;
};

// The spring-network specimen (seed 001) and the triaxial loading, as parsed.
struct SpringNetworkScenario {
  std::size_t particles = 0;
  Real volume_fraction = 0.64, mass = 1.0, diameter = 1.0, bond_cutoff = 1.5, pair_cutoff = 0.95, damping = 0.1;
  std::string material = "elastic_strong";
  std::size_t grains = 0;
  Real grain_volume_fraction = 0.64, plastic_stretch = 0.05, packing_overlap = 0.01;
  int packing_iterations = 20000;
  std::string data_file;  // resolved against the scenario's folder
  std::array<int, 3> replicate{1, 1, 1};  // copies along x, y, z
  // Bond (k, eps_p, eps_max) and pair (k_p) per class BB, BG, GG after the material preset.
  std::array<std::array<Real, 3>, 3> bond{};
  std::array<Real, 3> pair_k{1.0, 1.0, 1.0};
};

struct TriaxialScenario {
  std::string mode = "TXC";
  Real pressure = 0.0;       // in units of bulk_modulus
  Real bulk_modulus = 1.24;  // k/d
  Real strain_rate = 1e-4, gain = 0.0, max_strain = 0.15, stop_fraction = 0.0;
  Real pressure_tolerance = 0.005, preload_time = 20000.0, relax_time = 0.0;
  std::int64_t sample_every = 200;
  Real crack_cell = 1.0;
  Real modulus_strain = 1e-3, modulus_ramp_time = 200.0, modulus_hold_time = 400.0;
  int mesostructure_voxels = 0;
};

// Where a lab test's specimen comes from ([specimen]): a specimen file, or a material-genesis
// scenario run first; optionally carved (cut out of the block: grains whose centres lie outside
// the carving shape are removed with their interfaces).
struct CarveSpec {
  std::string shape;        // "" (none), "cuboid", "cylinder" (3D, axis z), "rectangle", "disk" (2D)
  Real H = 0.0, W = 0.0, D = 0.0;  // height (z in 3D, y in 2D), width (x; diameter), depth (y, 3D cuboid)
  std::optional<Vec3> center;      // default: the centre of the block's grain extents
};
struct SpecimenSource {
  std::string file;     // a specimen file (resolved against the scenario's folder), or
  std::string genesis;  // a genesis scenario run first (outputs in <out>/genesis)
  CarveSpec carve;
};

// A compression test (seed 000, Table 10) on a specimen made by material genesis.
struct CompressionSpec {
  int test_type = 1;          // T_t, ct_testType: 0 confined, 1 unconfined, 2 uniaxial strain
  Real Pc = 0.0;              // P_c, ct_Pc (Pa)
  Real e_rate = 0.0;          // eps_dot_a, ct_eRate (1/s)
  int load_code = 0;          // C_l, ct_loadCode
  Real load_fac = 0.9;        // alpha, ct_loadFac
  Real PTol = 1e-2;           // eps_P, ct_PTol
  Real ratio_limit = 1e-5;    // eps_lim, ct_ARatLimit
  std::int64_t step_limit = 2000000;  // n_lim, ct_stepLimit
  Real v_limit = 0.0;         // v_lim, ct_vLimit (0: 10 H eps_dot)
  std::vector<Real> stages;   // multi-stage axial-strain increments (negative: unloading)
  Real max_strain = 0.05;     // stop at this axial strain whatever happens
};

// The diametral-compression (Brazilian) test (seed 000, Table 11): a disk (2D) or a disk-shaped
// cylinder (3D, axis z) between two platens of width w and depth d that close along y.
struct DiametralSpec {
  Real w = 0.0, d = 0.0;      // {w, d}, dc_w, dc_d: platen width (x) and depth (z; 2D: 1) (m); 0: cover the specimen
  Real g0 = 0.0;              // g_0, dc_g0: initial platen gap (m); 0: the specimen's extent along y
  Real emod = 0.0;            // E_p*, dc_emod: platen effective modulus (Pa); 0: the vessel's mv_emod
  Real e_rate = 0.0;          // eps_dot_a, dc_eRate (1/s): each platen at 0.5 eps_dot g_0
  int load_code = 0;          // C_l, dc_loadCode
  Real load_fac = 0.9;        // alpha, dc_loadFac: ends when |F_a| <= alpha |F_a|_max
  Real ratio_limit = 1e-5;    // eps_lim, dc_ARatLimit
  std::int64_t step_limit = 2000000;  // dc_stepLimit
  std::vector<Real> stages;   // multi-stage axial-strain increments
  Real max_strain = 0.05;     // guard
};

// The direct-tension test (seed 000, Table 12): grip grains within t_g of each end along the
// height, pulled apart at the axial strain rate.
struct TensionSpec {
  Real tg = 0.0;              // t_g, tt_tg: grip thickness (m); 0: 0.1 H
  Real e_rate = 0.0;          // eps_dot_a, tt_eRate (1/s): each grip at 0.5 eps_dot h_0
  int load_code = 0;          // C_l, tt_loadCode
  Real load_fac = 0.9;        // alpha, tt_loadFac: ends when |sigma_a^m| <= alpha |sigma_a^m|_max
  std::vector<Real> stages;   // multi-stage axial-strain increments
  Real max_strain = 0.02;     // guard
};

// [soft_grains]: the SVE of deformable grains of seed 002 (docs/models/deformable_grain.md).
struct SoftGrainsSpec {
  std::string distribution = "uniform";
  Real r_min = 5e-3, r_max = 7.5e-3, beta_a = 1.0, beta_b = 1.0;  // Eq. (16), by number
  Real sve_size = 0.110, packing_fraction = 0.80, parent_size = 3.0, gap = 0.01;
  int realisation = 1, sve_samples = 500, lattice_count = 1, rings = 6;
  Real E = 0.45e6, nu = 0.495, density = 1000.0, mu = 0.2, contact_stiffness = 100.0;
};

// [compaction]: the uniaxial-strain compaction of the soft grains (docs/lab/compaction.md).
struct CompactionSpec {
  Real increment = 0.005, max_delta = 0.6, end_psi = 0.99, force_tolerance = 1e-6;
  int max_iterations = 200000, analyse_every = 1, connectivity = 4, permeability_classes = 10, pdf_bins = 20;
  Real void_resolution = 40.0, screen_a_min = 0.01, birth_death_a_min = 0.05, fit_sigma_min = 1e-3;
};

// [checkpoint]: when a run writes checkpoints (docs/checkpoints.md).
struct CheckpointSettings {
  std::int64_t every_steps = 0;  // 0: off
  Real every_seconds = 0.0;      // wall-clock (s); 0: off
  int keep = 2;
  bool at_end = false;
};

struct Scenario {
  std::string file;  // path as given
  std::string name, description;
  int dim = 3;
  std::string units = "SI";
  std::uint64_t seed = 10000;

  Box box;

  Real density = 0.0;
  std::string density_code = "grain";
  std::optional<CloudSpec> cloud;
  std::optional<LatticeSpec> lattice;
  std::vector<ParticleSpec> list;

  std::string contact_model = "linear";
  LinearContact::Params contact;

  std::vector<Wall> walls;

  Real dt = 0.0, safety = 0.1, local_damping = 0.0;
  Vec3 gravity = Vec3::Zero();

  Real skin = 0.1;  // in mean diameters
  int sort_every = 20;

  std::int64_t steps = 0, check_every = 100;
  Real end_time = 0.0, ratio_limit = 0.0;

  std::int64_t history_every = 100, snapshot_every = 0;
  bool snapshots = true, report = true;
  bool snapshot_bonds = true;  // output.snapshot_bonds: the bonds block of each snapshot
  std::string progress = "auto";

  std::vector<MeasureSpec> measures;

  std::optional<SpringNetworkScenario> spring_network;
  std::optional<TriaxialScenario> triaxial;
  std::optional<GenesisSpec> genesis;  // [material], [vessel], [packing]: material genesis
  std::optional<SpecimenSource> specimen;       // [specimen]: the specimen of a lab test
  std::optional<CompressionSpec> compression;   // [compression]
  std::optional<DiametralSpec> diametral;       // [diametral]
  std::optional<TensionSpec> tension;           // [tension]
  std::optional<SoftGrainsSpec> soft_grains;    // [soft_grains]
  std::optional<CompactionSpec> compaction;     // [compaction]
  bool lammps_data = false;

  CheckpointSettings checkpoint;
  // Hash of the scenario as run (overrides applied, [checkpoint] left out): a checkpoint is
  // continued only under the scenario that wrote it.
  std::uint64_t fingerprint = 0;

  std::string source_text;  // the scenario file as read, for the report
};

// A --set override: dotted key path (arrays of tables as name[k], 1-based) and a TOML value.
struct Override {
  std::string key;
  std::string value;
};

// Reads, applies overrides, validates and converts. Throws InputError with every problem found.
Scenario load_scenario(const std::string& path, const std::vector<Override>& overrides = {});
// The same from text (tests); `name` plays the role of the file name in messages.
Scenario parse_scenario(const std::string& text, const std::string& name, const std::vector<Override>& overrides = {});

// Validation only: every problem, without throwing (empty when the scenario is valid).
struct Diagnostic;
std::vector<Diagnostic> validate_scenario_text(const std::string& text, const std::string& name,
                                               const std::vector<Override>& overrides = {});

}  // namespace grainlab
