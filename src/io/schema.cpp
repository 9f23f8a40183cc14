#include "io/schema.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <unordered_map>

namespace grainlab {

bool Range::contains(double v) const {
  if (std::isnan(v)) return false;
  if (lo_open ? !(v > lo) : !(v >= lo)) return false;
  if (hi_open ? !(v < hi) : !(v <= hi)) return false;
  return true;
}

bool Range::bounded() const { return std::isfinite(lo) || std::isfinite(hi); }

static std::string num_text(double v) {
  if (std::isinf(v)) return v > 0 ? "inf" : "-inf";
  return fmt::format("{:g}", v);
}

std::string Range::text() const {
  return fmt::format("{}{}, {}{}", lo_open || std::isinf(lo) ? "(" : "[", num_text(lo), num_text(hi),
                     hi_open || std::isinf(hi) ? ")" : "]");
}

std::string KeyDef::parent() const {
  const auto dot = path.rfind('.');
  return dot == std::string::npos ? "" : path.substr(0, dot);
}

std::string KeyDef::leaf() const {
  const auto dot = path.rfind('.');
  return dot == std::string::npos ? path : path.substr(dot + 1);
}

std::string KeyDef::kind_text() const {
  switch (kind) {
    case KeyKind::Int: return "integer";
    case KeyKind::Float: return "number";
    case KeyKind::Bool: return "boolean";
    case KeyKind::String: return "string";
    case KeyKind::Choice: return "string";
    case KeyKind::Vector: return "vector (2 or 3 numbers, as dimension)";
    case KeyKind::Vector3: return "vector (3 numbers)";
    case KeyKind::IntVector: return "integers (2 or 3, as dimension)";
    case KeyKind::BoolVector: return "booleans (2 or 3, as dimension)";
    case KeyKind::FloatList: return "list of numbers";
    case KeyKind::IntList: return "list of integers";
    case KeyKind::Table: return "table";
    case KeyKind::TableArray: return "array of tables";
  }
  return "";
}

std::string KeyDef::allowed_text() const {
  if (kind == KeyKind::Choice) {
    std::string s = "one of ";
    for (std::size_t i = 0; i < choices.size(); ++i) s += (i ? ", \"" : "\"") + choices[i] + "\"";
    return s;
  }
  const bool list = kind == KeyKind::Vector || kind == KeyKind::Vector3 || kind == KeyKind::IntVector ||
                    kind == KeyKind::FloatList || kind == KeyKind::IntList;
  if ((kind == KeyKind::Int || kind == KeyKind::Float || list) && range.bounded())
    return (list ? "each in " : "") + range.text();
  return "";
}

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

Range closed(double a, double b) { return {a, b, false, false}; }
Range positive() { return {0.0, kInf, true, false}; }
Range nonneg() { return {0.0, kInf, false, false}; }
Range at_least(double a) { return {a, kInf, false, false}; }
Range half_open(double a, double b) { return {a, b, false, true}; }
Range open_closed(double a, double b) { return {a, b, true, false}; }

struct B {
  KeyDef d;
  B(std::string path, KeyKind kind) {
    d.path = std::move(path);
    d.kind = kind;
  }
  B& def(std::string v) { d.default_toml = std::move(v); return *this; }
  B& req() { d.required = true; return *this; }
  B& range(Range r) { d.range = r; return *this; }
  B& choices(std::vector<std::string> c) { d.choices = std::move(c); return *this; }
  B& units(std::string u) { d.units = std::move(u); return *this; }
  B& symbol(std::string s) { d.symbol = std::move(s); return *this; }
  B& meaning(std::string m) { d.meaning = std::move(m); return *this; }
  operator KeyDef() const { return d; }
};

std::vector<KeyDef> make_schema() {
  using K = KeyKind;
  std::vector<KeyDef> s;
  auto add = [&](const B& b) { s.push_back(b); };

  // ---------------------------------------------------------------- scenario
  add(B("scenario", K::Table).req().meaning("What this scenario is and how it is set up."));
  add(B("scenario.name", K::String).def("\"\"").meaning("Name used in outputs; empty means the file name without extension."));
  add(B("scenario.description", K::String).def("\"\"").meaning("Free text, copied into summary.json and the report."));
  add(B("scenario.dimension", K::Int).def("3").range(closed(2, 3))
          .meaning("2: disks of unit thickness in the xy-plane; 3: spheres."));
  add(B("scenario.units", K::Choice).def("\"SI\"").choices({"SI", "reduced"})
          .meaning("\"SI\": metres, kilograms, seconds. \"reduced\": the numbers are in the model's own units "
                   "(for the spring-network model: k, m, d and tau = sqrt(m/k)); the engine does not convert."));
  add(B("scenario.seed", K::Int).def("10000").range(closed(0, 1e15))
          .symbol("S_RN, pk_seed (seed 000, Table 7)")
          .meaning("Seed of the random-number generator (particle clouds, lattice jitter, random velocities). "
                   "The same seed gives the same run."));

  // ---------------------------------------------------------------- domain
  add(B("domain", K::Table).meaning("The box that holds the simulation. Required unless [spring_network] makes its own box."));
  add(B("domain.lo", K::Vector).req().units("m").meaning("Lower corner of the domain."));
  add(B("domain.hi", K::Vector).req().units("m").meaning("Upper corner of the domain; hi > lo on every axis."));
  add(B("domain.periodic", K::BoolVector).def("[false, false, false]")
          .meaning("Per axis: periodic (wraps) or bounded (a particle that leaves a bounded axis stops the run). "
                   "A periodic length must hold at least three neighbour cells (3 x (largest diameter + skin))."));
  add(B("domain.strain_rate", K::Vector).def("[0.0, 0.0, 0.0]").units("1/s")
          .meaning("True strain rate of each box length, applied about the box centre with particles remapped "
                   "affinely every step (negative compresses)."));

  // ---------------------------------------------------------------- particles
  add(B("particles", K::Table).meaning("The grains: their density and where they come from. At least one of "
                                         "particles.cloud, particles.lattice and particles.list must be given. Required "
                                         "unless [spring_network] makes the particles."));
  add(B("particles.density", K::Float).req().range(positive()).units("kg/m^3")
          .symbol("rho_v, cm_densityVal (seed 000, Table 1)")
          .meaning("Density value: the grain density, or the bulk density when density_code = \"bulk\"."));
  add(B("particles.density_code", K::Choice).def("\"grain\"").choices({"grain", "bulk"})
          .symbol("C_rho, cm_densityCode (seed 000, Table 1: 0 grain, 1 bulk)")
          .meaning("\"grain\": rho_g = rho_v. \"bulk\": rho_g = rho_v V_v / V_g, with V_v the domain volume "
                   "(area in 2D) and V_g the total grain volume, so the specimen has the given bulk density."));

  add(B("particles.cloud", K::Table).meaning("A cloud of grains at random non-overlapping positions in a region "
                                             "(random sequential addition)."));
  add(B("particles.cloud.count", K::Int).req().range(closed(1, 1e9)).meaning("Number of grains."));
  add(B("particles.cloud.diameter_lo", K::Float).req().range(positive()).units("m")
          .symbol("D_l, cm_Dlo (seed 000, Table 1)").meaning("Lower diameter of the size distribution."));
  add(B("particles.cloud.diameter_up", K::Float).req().range(positive()).units("m")
          .symbol("D_u, cm_Dup (seed 000, Table 1)").meaning("Upper diameter; diameter_up >= diameter_lo."));
  add(B("particles.cloud.distribution", K::Choice).def("\"uniform\"").choices({"uniform", "gaussian"})
          .symbol("T_SD, cm_typeSD (seed 000, Table 1: 0 uniform, 1 gaussian)")
          .meaning("\"uniform\": diameters uniform in [D_l, D_u] by number. \"gaussian\": normal with mean "
                   "(D_l + D_u)/2 and standard deviation (D_u - D_l)/6, truncated to [D_l, D_u]."));
  add(B("particles.cloud.diameter_mult", K::Float).def("1.0").range(positive())
          .symbol("D_mult, cm_Dmult (seed 000, Table 1)").meaning("Diameter multiplier applied to every drawn diameter."));
  add(B("particles.cloud.region_lo", K::Vector).req().units("m").meaning("Lower corner of the region the centres are placed in."));
  add(B("particles.cloud.region_hi", K::Vector).req().units("m").meaning("Upper corner of the region; whole grains fit inside it."));
  add(B("particles.cloud.velocity_sd", K::Float).def("0.0").range(nonneg()).units("m/s")
          .meaning("Standard deviation of a random initial velocity, per component (a granular gas)."));
  add(B("particles.cloud.attempts", K::Int).def("1000").range(closed(1, 1e7))
          .meaning("Placement attempts per grain before the cloud is declared too dense for its region."));

  add(B("particles.lattice", K::Table).meaning("Grains of one radius on a regular lattice."));
  add(B("particles.lattice.kind", K::Choice).req().choices({"square", "hexagonal", "cubic", "fcc"})
          .meaning("2D: \"square\" or \"hexagonal\"; 3D: \"cubic\" (simple cubic) or \"fcc\"."));
  add(B("particles.lattice.counts", K::IntVector).req().range(closed(1, 1e6))
          .meaning("Unit cells per axis (square, cubic: one grain per cell; hexagonal: one grain per cell with "
                   "alternate rows offset by half a spacing; fcc: four grains per cubic cell)."));
  add(B("particles.lattice.spacing", K::Float).req().range(positive()).units("m")
          .meaning("Distance between nearest-neighbour centres."));
  add(B("particles.lattice.radius", K::Float).req().range(positive()).units("m").meaning("Grain radius."));
  add(B("particles.lattice.origin", K::Vector).def("[0.0, 0.0, 0.0]").units("m").meaning("Centre of the first grain."));
  add(B("particles.lattice.jitter", K::Float).def("0.0").range(half_open(0.0, 0.5))
          .meaning("Random displacement of every centre, uniform in +-jitter x spacing per component."));
  add(B("particles.lattice.velocity_sd", K::Float).def("0.0").range(nonneg()).units("m/s")
          .meaning("Standard deviation of a random initial velocity, per component."));

  add(B("particles.list", K::TableArray).meaning("Individual grains, one [[particles.list]] table each."));
  add(B("particles.list[].position", K::Vector).req().units("m").meaning("Centre."));
  add(B("particles.list[].radius", K::Float).req().range(positive()).units("m").meaning("Radius."));
  add(B("particles.list[].velocity", K::Vector).def("[0.0, 0.0, 0.0]").units("m/s").meaning("Initial velocity."));
  add(B("particles.list[].angular_velocity", K::Vector3).def("[0.0, 0.0, 0.0]").units("rad/s")
          .meaning("Initial angular velocity (2D: only the z component may be non-zero)."));
  add(B("particles.list[].fix_velocity", K::Bool).def("false")
          .meaning("Keep the initial velocity whatever the forces (a driven grain)."));
  add(B("particles.list[].fix_spin", K::Bool).def("false")
          .meaning("Keep the initial angular velocity whatever the moments (rotation held fixed)."));

  // ---------------------------------------------------------------- contact
  add(B("contact", K::Table).meaning("The grain-grain contact model. Required unless [spring_network] sets the laws."));
  add(B("contact.model", K::Choice).def("\"linear\"").choices({"linear"})
          .meaning("Contact model at grain-grain contacts (docs/models/). \"linear\": the linear model."));
  add(B("contact.emod", K::Float).req().range(positive()).units("Pa")
          .symbol("E*, lnm_emod (seed 000, Table 2)")
          .meaning("Effective modulus: kn = A E*/L (docs/models/linear.md). The seed's placeholder default 0 "
                   "would give no stiffness, so a value is required."));
  add(B("contact.krat", K::Float).req().range(positive())
          .symbol("kappa*, lnm_krat (seed 000, Table 2)")
          .meaning("Stiffness ratio kn/ks. The seed's placeholder default 0 would give infinite shear "
                   "stiffness, so a value is required."));
  add(B("contact.fric", K::Float).def("0.0").range(nonneg())
          .symbol("mu, lnm_fric (seed 000, Table 2)").meaning("Friction coefficient (Coulomb slip at |Fs| = mu Fn)."));
  add(B("contact.dn", K::Float).def("0.0").range(nonneg())
          .meaning("Normal critical-damping ratio beta_n of the contact dashpot (viscous damping; 1 is critical)."));
  add(B("contact.ds", K::Float).def("0.0").range(nonneg())
          .meaning("Shear critical-damping ratio beta_s of the contact dashpot (acts while not sliding)."));


  // ---------------------------------------------------------------- spring network (seed 001)
  add(B("spring_network", K::Table).meaning(
      "The spring-network bonded-particle model of seed 001 (docs/models/spring_network.md): point particles "
      "in a periodic cube, bonded to every neighbour within the bond cutoff, optionally with a filler/binder "
      "mesostructure. Units are reduced: k (binder bond stiffness), m, d, tau = sqrt(m/k)."));
  add(B("spring_network.particles", K::Int).range(closed(2, 1e9)).symbol("N (seed 001, section 2.1)")
          .meaning("Number of particles of the random packing; required unless data_file is given."));
  add(B("spring_network.volume_fraction", K::Float).def("0.64").range(open_closed(0.0, 0.74)).symbol("phi (seed 001, section 2.1)")
          .meaning("Volume fraction of the particle packing (spheres of diameter d); sets the cube side."));
  add(B("spring_network.mass", K::Float).def("1.0").range(positive()).units("m").symbol("m").meaning("Particle mass."));
  add(B("spring_network.diameter", K::Float).def("1.0").range(positive()).units("d").symbol("d").meaning("Particle diameter."));
  add(B("spring_network.bond_cutoff", K::Float).def("1.5").range(open_closed(0.0, 3.0)).units("d")
          .meaning("Every pair closer than this is bonded (about 15 bonds per particle at 1.5 d)."));
  add(B("spring_network.pair_cutoff", K::Float).def("0.95").range(open_closed(0.0, 1.0)).units("d").symbol("r_c (Eq. 3)")
          .meaning("Cutoff of the pair repulsion between unbonded particles."));
  add(B("spring_network.damping", K::Float).def("0.1").range(nonneg()).units("m/tau").symbol("Gamma (Eq. 2, 3)")
          .meaning("Damping strength: radial bond drag Gamma, pair damping 10 Gamma."));
  add(B("spring_network.material", K::Choice).def("\"elastic_strong\"")
          .choices({"elastic_strong", "elastic_plastic_strong", "elastic_weak", "elastic_plastic_weak"})
          .symbol("Table 1 (seed 001)")
          .meaning("Preset of the four Table 1 materials: eps_p,BB = 0.5 (elastic) or 0.05 (plastic) binder, "
                   "eps_max,BG = 0.5 (strong) or 0.05 (weak) interface, eps_p,BG = eps_p,BB, eps_max,BB = 0.5; "
                   "k_b = k for BB and BG, 10 k for GG (never breaking); k_p = k. Keys under bonds and pairs override it."));
  add(B("spring_network.grains", K::Int).def("0").range(closed(0, 1e7)).symbol("N_g (seed 001, section 2.2)")
          .meaning("Number of filler grains of the mesostructure stencil; 0 makes a bulk binder sample."));
  add(B("spring_network.grain_volume_fraction", K::Float).def("0.64").range(open_closed(0.0, 0.74))
          .meaning("Volume fraction of the grain packing that serves as the stencil."));
  add(B("spring_network.plastic_stretch", K::Float).def("0.05").range(positive()).symbol("eps_pd (seed 001, section 3.2)")
          .meaning("A binder bond counts as plastically activated once r/r_0 - 1 has reached this."));
  add(B("spring_network.packing_iterations", K::Int).def("20000").range(closed(1, 1e8))
          .meaning("Iteration limit of the overlap removal (FIRE) of each packing."));
  add(B("spring_network.packing_overlap", K::Float).def("0.01").range(positive()).units("d")
          .meaning("Overlap removal stops once every overlap is below this."));
  add(B("spring_network.data_file", K::String).def("\"\"")
          .meaning("Read particles and bonds from this LAMMPS data file (atom style bond or bpm/sphere; atom type 1 "
                   "binder, 2 grain; bond type 1 BB, 2 BG, 3 GG) instead of making them. Relative to the scenario file."));
  add(B("spring_network.replicate", K::IntVector).def("[1, 1, 1]").range(closed(1, 1000))
          .meaning("Copies of the periodic specimen along x, y and z (LAMMPS's replicate), made or read: "
                   "the specimen is tiled, bonds across its faces join the neighbouring copies, and each copy's "
                   "grains are grains of their own. A large specimen from a small one, periodic at the small box."));
  add(B("spring_network.bonds", K::Table).meaning("Bond parameters per class: BB binder-binder, BG binder-grain, GG grain-grain."));
  for (const char* c : {"BB", "BG", "GG"}) {
    const std::string base = std::string("spring_network.bonds.") + c;
    add(B(base, K::Table).meaning(std::string("Bond parameters of class ") + c + " (Eq. 1); absent keys come from the material."));
    add(B(base + ".k", K::Float).range(positive()).units("k").symbol(std::string("k_b,") + c).meaning("Bond stiffness."));
    add(B(base + ".eps_p", K::Float).range(positive()).symbol(std::string("eps_p,") + c)
            .meaning("Plastic onset strain; eps_p >= eps_max makes the bond elastic."));
    add(B(base + ".eps_max", K::Float).range(positive()).symbol(std::string("eps_max,") + c)
            .meaning("Breaking strain, from r_0 (1e9: never breaks)."));
  }
  add(B("spring_network.pairs", K::Table).meaning("Pair repulsion stiffness per class (Eq. 3); absent keys come from the material."));
  add(B("spring_network.pairs.k_BB", K::Float).range(positive()).units("k").symbol("k_p,BB").meaning("Binder-binder pair stiffness."));
  add(B("spring_network.pairs.k_BG", K::Float).range(positive()).units("k").symbol("k_p,BG").meaning("Binder-grain pair stiffness."));
  add(B("spring_network.pairs.k_GG", K::Float).range(positive()).units("k").symbol("k_p,GG").meaning("Grain-grain pair stiffness."));

  // ---------------------------------------------------------------- triaxial (seed 001, section 2.3)
  add(B("triaxial", K::Table).meaning("Loading of a periodic specimen at constant mean pressure (docs/lab/triaxial.md)."));
  add(B("triaxial.mode", K::Choice).def("\"TXC\"").choices({"TXC", "TXE", "hydrostatic", "moduli"})
          .meaning("\"TXC\": triaxial compression, eps_z = -2 eps/sqrt(3), eps_x = eps_y = eps/sqrt(3); \"TXE\": the "
                   "rates inverted; \"hydrostatic\": every axis at -eps (compression), no pressure control; "
                   "\"moduli\": small hydrostatic and uniaxial strains with relaxation, giving B and nu."));
  add(B("triaxial.pressure", K::Float).def("0.0").range(nonneg()).units("B").symbol("P_T (Eq. 4)")
          .meaning("Target mean pressure, in units of the binder bulk modulus (the seed's 0, 0.04, ... 0.32)."));
  add(B("triaxial.bulk_modulus", K::Float).def("1.24").range(positive()).units("k/d").symbol("B (seed 001, section 2.2)")
          .meaning("Binder bulk modulus B: the unit of every reported stress and of pressure; the seed's measured "
                   "value by default (examples/composite/binder_bulk.toml measures it)."));
  add(B("triaxial.strain_rate", K::Float).def("1e-4").range(positive()).units("1/tau").symbol("eps_dot (Eq. 5)")
          .meaning("Shear strain rate, sqrt of the second invariant of the deviatoric strain rate; the seed uses "
                   "1e-6 (quasi-static); faster rates raise the stresses (docs/lab/triaxial.md)."));
  add(B("triaxial.gain", K::Float).def("0.0").range(nonneg()).units("d/(k tau)").symbol("c_g (Eq. 4)")
          .meaning("Gain of the mean-pressure control. 0: automatic, the seed's 1e-3 scaled with the strain rate "
                   "(1e-3 x eps_dot / 1e-6, at most 0.2), which keeps the control's lag |P - P_T| ~ (dP/d eps) "
                   "eps_dot / (c_g B) at the seed's level."));
  add(B("triaxial.max_strain", K::Float).def("0.15").range(open_closed(0.0, 10.0))
          .meaning("Stop at this shear strain (eps_dot t); hydrostatic: at this volumetric strain magnitude."));
  add(B("triaxial.stop_fraction", K::Float).def("0.0").range(half_open(0.0, 1.0))
          .meaning("Stop once the shear stress has fallen below this fraction of its peak (0: never)."));
  add(B("triaxial.pressure_tolerance", K::Float).def("0.005").range(positive()).units("B")
          .meaning("Before loading, the specimen is brought to P_T by the pressure control until |P - P_T| is "
                   "below this."));
  add(B("triaxial.preload_time", K::Float).def("20000.0").range(nonneg()).units("tau")
          .meaning("Time limit of that preload (the run stops with an error if P_T is not reached)."));
  add(B("triaxial.relax_time", K::Float).def("0.0").range(nonneg()).units("tau")
          .meaning("Hold at P_T after the preload, before loading."));
  add(B("triaxial.sample_every", K::Int).def("200").range(closed(1, 1e9))
          .meaning("Steps between history rows (stress, strain, invariants, bond fractions, cracks)."));
  add(B("triaxial.crack_cell", K::Float).def("1.0").range(positive()).units("d")
          .meaning("Cell side of the crack clustering (seed 001, section 3.3: d)."));
  add(B("triaxial.modulus_strain", K::Float).def("1e-3").range(open_closed(0.0, 0.1))
          .meaning("moduli: magnitude of the small hydrostatic and uniaxial strains."));
  add(B("triaxial.modulus_ramp_time", K::Float).def("200.0").range(positive()).units("tau")
          .meaning("moduli: time over which each small strain is applied."));
  add(B("triaxial.modulus_hold_time", K::Float).def("400.0").range(positive()).units("tau")
          .meaning("moduli: relaxation time at the strained state before the stress is read."));
  add(B("triaxial.mesostructure_voxels", K::Int).def("0").range(closed(0, 1000))
          .meaning("Voxels per side for the mesostructure statistics (Appendix A: 200); 0 skips them."));

  // ---------------------------------------------------------------- walls
  add(B("walls", K::TableArray).meaning("Rigid walls, one [[walls]] table each (docs/walls.md)."));
  add(B("walls[].name", K::String).def("\"\"").meaning("Name used in history.csv columns; empty means wall<k>."));
  add(B("walls[].type", K::Choice).req().choices({"plane", "segment", "cylinder"})
          .meaning("\"plane\" (half-space; a line in 2D), \"segment\" (2D only), \"cylinder\" (3D only, "
                   "particles inside)."));
  add(B("walls[].point", K::Vector).units("m").meaning("plane: a point of the plane; cylinder: centre of its base. Required for those types."));
  add(B("walls[].normal", K::Vector).meaning("plane: normal pointing into the particles' side (any length but zero). Required for planes."));
  add(B("walls[].p1", K::Vector).units("m").meaning("segment: first end point. Required for segments."));
  add(B("walls[].p2", K::Vector).units("m").meaning("segment: second end point. Required for segments."));
  add(B("walls[].axis", K::Vector).meaning("cylinder: axis direction (any length but zero). Required for cylinders."));
  add(B("walls[].radius", K::Float).range(positive()).units("m").meaning("cylinder: inner radius. Required for cylinders."));
  add(B("walls[].height", K::Float).def("0.0").range(nonneg()).units("m")
          .meaning("cylinder: length along the axis from point; 0 means infinite."));
  add(B("walls[].velocity", K::Vector).def("[0.0, 0.0, 0.0]").units("m/s").meaning("Translation velocity."));
  add(B("walls[].radial_velocity", K::Float).def("0.0").units("m/s").meaning("cylinder: rate of change of the radius."));
  add(B("walls[].emod", K::Float).req().range(positive()).units("Pa")
          .symbol("E_v*, mv_emod (seed 000, Table 6)")
          .meaning("Effective modulus of the wall contacts: kn = A E_v*/R (L = R1 for ball-wall)."));
  add(B("walls[].krat", K::Float).def("1.0").range(positive())
          .meaning("Stiffness ratio kn/ks of the wall contacts (acts only with friction)."));
  add(B("walls[].fric", K::Float).def("0.0").range(nonneg())
          .meaning("Friction coefficient of the wall contacts; 0 (frictionless) as fistPkg's vessel walls."));
  add(B("walls[].dn", K::Float).def("0.0").range(nonneg()).meaning("Normal critical-damping ratio of the wall contacts."));
  add(B("walls[].ds", K::Float).def("0.0").range(nonneg()).meaning("Shear critical-damping ratio of the wall contacts."));

  // ---------------------------------------------------------------- integration
  add(B("integration", K::Table).meaning("Time integration (docs/integration.md)."));
  add(B("integration.dt", K::Float).def("0.0").range(nonneg()).units("s")
          .meaning("Time step; 0 means automatic: safety x the critical time step estimate. A given dt larger "
                   "than the estimate is refused."));
  add(B("integration.safety", K::Float).def("0.1").range(open_closed(0.0, 1.0))
          .meaning("Safety factor on the critical time step estimate (used when dt = 0). The default resolves a "
                   "binary collision with about 22 steps."));
  add(B("integration.local_damping", K::Float).def("0.0").range(closed(0.0, 0.7))
          .symbol("alpha, cm_localDampFac (seed 000, Table 1)")
          .meaning("Local damping factor: F_d = -alpha |F| sign(v) on every degree of freedom."));
  add(B("integration.gravity", K::Vector).def("[0.0, 0.0, 0.0]").units("m/s^2").meaning("Gravitational acceleration."));

  // ---------------------------------------------------------------- neighbor
  add(B("neighbor", K::Table).meaning("Neighbour search (docs/neighbor.md)."));
  add(B("neighbor.skin", K::Float).def("0.1").range(open_closed(0.0, 10.0)).units("mean diameters")
          .meaning("Verlet skin. Lists hold pairs whose surfaces are within the skin and are rebuilt when some "
                   "pair may have closed it."));
  add(B("neighbor.sort_every", K::Int).def("20").range(closed(0, 1e9))
          .meaning("Re-sort particles in Morton order every this many list builds (0: never)."));

  // ---------------------------------------------------------------- run
  add(B("run", K::Table).meaning("How long to run and when to stop. Required unless [triaxial] decides."));
  add(B("run.steps", K::Int).range(closed(1, 1e15))
          .symbol("n_lim, pk_stepLimit (seed 000, Table 7)")
          .meaning("Step limit: the run stops after this many steps. Required, except with [spring_network] where "
                   "the test ends by strain (and this, if given, is a further limit)."));
  add(B("run.end_time", K::Float).def("0.0").range(nonneg()).units("s").meaning("Stop once the simulated time reaches this; 0: no limit."));
  add(B("run.ratio_limit", K::Float).def("0.0").range(nonneg())
          .symbol("epsilon_lim, pk_ARatLimit (seed 000, Table 7)")
          .meaning("Equilibrium-ratio limit: stop once the mean unbalanced force over the mean contact force "
                   "falls below it (0: off)."));
  add(B("run.check_every", K::Int).def("100").range(closed(1, 1e9)).meaning("Steps between checks of the stop conditions."));

  // ---------------------------------------------------------------- output
  // ---------------------------------------------------------------- soft grains (seed 002)
  add(B("soft_grains", K::Table).meaning(
      "A periodic 2D statistical volume element of deformable grains (seed 002; docs/models/deformable_grain.md): "
      "radii from a beta size distribution (Eq. 16), a parent assembly packed to the initial packing fraction, "
      "sub-cells sampled from it as Appendix A describes, each grain a disk of plane-strain neo-Hookean triangles "
      "(Eq. 1). Needs scenario.dimension = 2 and [compaction]. SI units."));
  add(B("soft_grains.distribution", K::Choice).def("\"uniform\"")
          .choices({"uniform", "narrow_gaussian", "wide_gaussian", "beta", "square_lattice"}).symbol("PSD (seed 002, Table 1)")
          .meaning("uniform: 5-7.5 mm, a = b = 1; narrow_gaussian: 4-6 mm, a = b = 3; wide_gaussian: 2-8 mm, a = 1.5, "
                   "b = 2.8 (mean radius 4.09 mm as Table 1); beta: r_min, r_max, beta_a and beta_b as given; "
                   "square_lattice: lattice_count^2 equal grains of radius r_max touching in a square lattice "
                   "(the seed's square-packing limit, psi_0 = pi/4). Keys given override the preset."));
  add(B("soft_grains.r_min", K::Float).range(positive()).units("m").symbol("r_0 lower bound (Appendix A)")
          .meaning("Smallest grain radius (default by distribution)."));
  add(B("soft_grains.r_max", K::Float).range(positive()).units("m").symbol("r_0 upper bound (Appendix A)")
          .meaning("Largest grain radius (default by distribution; square_lattice: 6.25e-3)."));
  add(B("soft_grains.beta_a", K::Float).range(positive()).symbol("a (Eq. 16)")
          .meaning("First shape parameter of the beta distribution of x = (r - r_min)/(r_max - r_min), by number."));
  add(B("soft_grains.beta_b", K::Float).range(positive()).symbol("b (Eq. 16)").meaning("Second shape parameter."));
  add(B("soft_grains.sve_size", K::Float).range(positive()).units("m").symbol("l_sve (Table 1)")
          .meaning("Side of the square SVE (default 0.110 uniform, 0.050 Gaussian, as Table 1)."));
  add(B("soft_grains.packing_fraction", K::Float).def("0.80").range(closed(0.3, 0.84)).symbol("psi_0 (Table 1)")
          .meaning("Packing fraction of the parent assembly (the grains' area over the cell's)."));
  add(B("soft_grains.realisation", K::Int).def("1").range(closed(1, 1e6)).symbol("N_sve (Appendix A)")
          .meaning("Which SVE: the k-th kept sub-cell, closest to the parent's packing fraction first. "
                   "Realisations of one study share scenario.seed (one parent) and differ in this key."));
  add(B("soft_grains.parent_size", K::Float).def("3.0").range(closed(1.0, 100.0)).units("l_sve")
          .meaning("Side of the periodic parent assembly (L_0, Appendix A) in SVE sides."));
  add(B("soft_grains.sve_samples", K::Int).def("500").range(closed(1, 1e7))
          .meaning("Sub-cells sampled at random positions of the parent (O(10^2-10^3), Appendix A)."));
  add(B("soft_grains.gap", K::Float).def("0.01").range(closed(0.0, 0.2)).units("r")
          .meaning("The parent is packed with radii (1 + gap) r, so that neighbouring grains start at least 2 gap r apart "
                   "(stress-free, Fig. 2)."));
  add(B("soft_grains.lattice_count", K::Int).def("1").range(closed(1, 1000))
          .meaning("square_lattice: grains per side of the periodic cell."));
  add(B("soft_grains.E", K::Float).def("0.45e6").range(positive()).units("Pa").symbol("E (Eq. 1)").meaning("Young's modulus of the grains."));
  add(B("soft_grains.nu", K::Float).def("0.495").range(half_open(-0.99, 0.5)).symbol("nu (Eq. 1)")
          .meaning("Poisson's ratio of the grains (the seed: 0.495, 0.34, 0.20)."));
  add(B("soft_grains.density", K::Float).def("1000").range(positive()).units("kg/m^3")
          .meaning("Grain density (lumped into the nodes; the quasi-static results do not depend on it)."));
  add(B("soft_grains.rings", K::Int).def("6").range(closed(2, 100))
          .meaning("Mesh rings of a grain of the mean radius (6 rings^2 triangles; other grains scale with their radius, at least 3)."));
  add(B("soft_grains.mu", K::Float).def("0.2").range(nonneg()).symbol("mu (seed 002, section 2)").meaning("Coulomb friction between grains."));
  add(B("soft_grains.contact_stiffness", K::Float).def("100").range(closed(1.0, 1e6)).units("E")
          .meaning("Penalty stiffness of the grain contacts in units of E (per m of overlap, per m of thickness); "
                   "the seed's hard contact is its limit."));

  add(B("compaction", K::Table).meaning(
      "Uniaxial-strain compaction (eps_xx = 0) of [soft_grains] by increments of the cell height, each relaxed "
      "to static equilibrium (the seed's quasi-static constant-velocity loading), with the void analysis of every "
      "state (docs/lab/compaction.md)."));
  add(B("compaction.increment", K::Float).def("0.005").range(open_closed(0.0, 0.1)).units("l_sve").symbol("d Delta_bar")
          .meaning("Displacement of the top boundary per state."));
  add(B("compaction.max_delta", K::Float).def("0.6").range(open_closed(0.0, 0.9)).units("l_sve")
          .meaning("The run ends at this normalised displacement Delta_bar if psi has not reached end_psi."));
  add(B("compaction.end_psi", K::Float).def("0.99").range(open_closed(0.5, 1.0)).symbol("psi")
          .meaning("The run ends at this packing fraction (the seed compacts to psi -> 1)."));
  add(B("compaction.force_tolerance", K::Float).def("1e-6").range(positive()).units("E r_mean")
          .meaning("A state is in equilibrium when the largest nodal force is below this."));
  add(B("compaction.max_iterations", K::Int).def("200000").range(closed(1, 1e9))
          .meaning("FIRE iterations allowed per state (a state that does not converge is kept and counted)."));
  add(B("compaction.analyse_every", K::Int).def("1").range(closed(1, 1e6)).meaning("States between void analyses."));
  add(B("compaction.void_resolution", K::Float).def("40").range(closed(2.0, 2000.0)).units("cells per r_mean")
          .meaning("Grid of the void analysis: the mean radius over the cell edge (summary.void_grid reports the counts "
                   "at half and twice this)."));
  add(B("compaction.connectivity", K::Int).def("4").range(closed(4, 8))
          .meaning("4: void cells join through edges; 8: also through corners."));
  add(B("compaction.screen_a_min", K::Float).def("0.01").range(nonneg()).units("pi r_mean^2")
          .meaning("Voids smaller than this are screened (not counted): by default about two elements of a mean grain "
                   "of 6 rings, the smallest void the mesh resolves (docs/lab/compaction.md shows how the count depends on it)."));
  add(B("compaction.birth_death_a_min", K::Float).def("0.05").range(positive()).units("pi r_mean^2").symbol("a_min (Eq. 4, Table 2)")
          .meaning("The smallest distinct void of the birth-death capacity K = A_v / a_min."));
  add(B("compaction.permeability_classes", K::Int).def("10").range(closed(1, 1000)).symbol("n (Eq. 15)")
          .meaning("Classes of equal void area of Marshall's permeability."));
  add(B("compaction.fit_sigma_min", K::Float).def("1e-3").range(nonneg()).units("E*")
          .meaning("Eq. (14) is fitted to the states with |sigma_bar| at least this (the first contacts of a loose "
                   "assembly carry stresses of the order of the equilibrium tolerance)."));
  add(B("compaction.pdf_bins", K::Int).def("20").range(closed(2, 1000)).meaning("Bins of the void PDFs (void_pdfs.csv)."));

  add(B("output", K::Table).meaning("What the run writes (docs/outputs.md)."));
  add(B("output.history_every", K::Int).def("100").range(closed(1, 1e12)).meaning("Steps between rows of history.csv."));
  add(B("output.snapshot_every", K::Int).def("0").range(closed(0, 1e12))
          .meaning("Steps between VTU snapshots; 0: the initial and final states only."));
  add(B("output.snapshots", K::Bool).def("true").meaning("Write VTU snapshots and the .pvd series."));
  add(B("output.snapshot_bonds", K::Bool).def("true")
          .meaning("Write the bonds block of each snapshot (a line per bond or interface, broken ones flagged; about 90 "
                   "bytes per bond: 5 MB for an 8000-particle spring network). false keeps the snapshots small."));
  add(B("output.report", K::Bool).def("true").meaning("Write report.html at the end of the run."));
  add(B("output.lammps_data", K::Bool).def("false")
          .meaning("Write the specimen as specimen.data (LAMMPS data file, atom style bond) before the test."));
  add(B("output.progress", K::Choice).def("\"auto\"").choices({"auto", "on", "off"})
          .meaning("Progress line on stderr: \"auto\" when stderr is a terminal."));

  // ---------------------------------------------------------------- checkpoint
  add(B("checkpoint", K::Table).meaning("Checkpoints of the run, for exact restarts (docs/checkpoints.md). Written "
                                        "by every driver (genesis, lab tests, spring-network tests, soft-grain "
                                        "compaction, plain runs); changing this table does not make a "
                                        "checkpoint foreign to its scenario."));
  add(B("checkpoint.every_steps", K::Int).def("0").range(closed(0, 1e15))
          .meaning("Write a checkpoint at the first history sample at least this many steps after the last one (0: off; "
                   "soft-grain compaction counts states)."));
  add(B("checkpoint.every_seconds", K::Float).def("0.0").range(nonneg()).units("s")
          .meaning("Write a checkpoint at the first history sample at least this much wall-clock time after the last "
                   "one (0: off)."));
  add(B("checkpoint.keep", K::Int).def("2").range(closed(1, 1000))
          .meaning("Checkpoints kept in <out>/checkpoints: older ones are deleted once a newer one is complete."));
  add(B("checkpoint.at_end", K::Bool).def("false").meaning("Also write a checkpoint of the final state (a genesis: of the packed state, "
                                                           "before finalization)."));

  // ---------------------------------------------------------------- measure
  add(B("measure", K::TableArray).meaning("Measurement regions, one [[measure]] table each: porosity and "
                                          "coordination number inside them (docs/outputs.md)."));
  add(B("measure[].name", K::String).def("\"\"").meaning("Name used in outputs; empty means m<k>."));
  add(B("measure[].shape", K::Choice).req().choices({"box", "sphere"}).meaning("\"box\" or \"sphere\" (a circle in 2D)."));
  add(B("measure[].lo", K::Vector).units("m").meaning("box: lower corner. Required for boxes."));
  add(B("measure[].hi", K::Vector).units("m").meaning("box: upper corner. Required for boxes."));
  add(B("measure[].center", K::Vector).units("m").meaning("sphere: centre. Required for spheres."));
  add(B("measure[].radius", K::Float).range(positive()).units("m").meaning("sphere: radius. Required for spheres."));

  // ---------------------------------------------------------------- material genesis (seed 000)
  add(B("material", K::Table).meaning(
      "A bonded rock (or granular) material made by material genesis (seed 000, Tables 1-5): its common "
      "parameters, its linear material group and the groups of its type. With [material], also give "
      "[vessel] and [packing]; [domain], [particles], [contact] and [run] are not used. See "
      "docs/genesis/material_genesis.md and docs/models/bonded_materials.md."));
  add(B("material.cm_matName", K::String).def("\"PFCmat\"").symbol("N_mt, cm_matName (Table 1)").meaning("Material name (for titles and outputs)."));
  add(B("material.cm_matNameSAV", K::String).def("\"PFCmat\"").symbol("N_ms, cm_matNameSAV (Table 1)").meaning("Material name for saved-state file names (specimen file)."));
  add(B("material.cm_matType", K::Int).def("0").range(closed(0, 5)).symbol("T_m, cm_matType (Table 1)")
          .meaning("Material-type code: 0 linear, 1 contact-bonded, 2 parallel-bonded, 3 soft-bonded, 4 flat-jointed, "
                   "5 user-defined. This version makes 0-4; 5 is rejected."));
  add(B("material.cm_localDampFac", K::Float).def("0.0").range(closed(0, 0.7)).symbol("alpha, cm_localDampFac (Table 1)").meaning("Local-damping factor."));
  add(B("material.cm_densityCode", K::Int).def("0").range(closed(0, 1)).symbol("C_rho, cm_densityCode (Table 1)")
          .meaning("0: cm_densityVal is the grain density; 1: it is the bulk density, rho_g = rho_v V_v / V_g (vessel and grain volumes)."));
  add(B("material.cm_densityVal", K::Float).req().range(positive()).units("kg/m^3").symbol("rho_v, cm_densityVal (Table 1)").meaning("Density value."));
  add(B("material.cm_shape", K::Int).def("0").range(closed(0, 1)).symbol("S_g, cm_shape (Table 1)")
          .meaning("Grain-shape code: 0 all balls, 1 all clumps (clumps are not available in this version)."));
  add(B("material.cm_nSD", K::Int).range(at_least(1)).symbol("n_SD, cm_nSD (Table 1)")
          .meaning("Number of size distributions; optional, and when given it must equal the length of the cm_* lists."));
  add(B("material.cm_typeSD", K::IntList).range(closed(0, 1)).symbol("T_SD, cm_typeSD (Table 1)")
          .meaning("Size-distribution type of each distribution: 0 uniform, 1 gaussian (mean (D_l + D_u)/2, standard deviation "
                   "(D_u - D_l)/6, truncated to [D_l, D_u]). Default: all uniform."));
  add(B("material.cm_Dlo", K::FloatList).req().range(positive()).units("m").symbol("D_l, cm_Dlo (Table 1)").meaning("Lower diameter of each distribution."));
  add(B("material.cm_Dup", K::FloatList).req().range(positive()).units("m").symbol("D_u, cm_Dup (Table 1)").meaning("Upper diameter of each distribution, >= D_l."));
  add(B("material.cm_Vfrac", K::FloatList).range(open_closed(0, 1)).symbol("phi, cm_Vfrac (Table 1)")
          .meaning("Volume fraction of each distribution; they sum to 1. Default: [1.0] for one distribution."));
  add(B("material.cm_Dmult", K::Float).def("1.0").range(positive()).symbol("D_mult, cm_Dmult (Table 1)").meaning("Diameter multiplier (shifts every distribution)."));
  for (const char* g : {"lnm", "cbm", "pbm"}) {
    const std::string grp = g;
    const std::string table = grp == "lnm" ? "Table 2" : grp == "cbm" ? "Table 3" : "Table 4";
    const std::string which = grp == "lnm" ? "Linear material group (contacts that form after finalization; the linear material's own contacts; the soft-bonded material's packing)"
                                           : "Linear group of the " + std::string(grp == "cbm" ? "contact-bonded" : "parallel-bonded") + " material (packing and bonded contacts)";
    add(B("material." + grp + "_emod", K::Float).def("0.0").range(nonneg()).units("Pa").symbol("E*, " + grp + "_emod (" + table + ")").meaning(which + ": effective modulus."));
    add(B("material." + grp + "_krat", K::Float).def("0.0").range(nonneg()).symbol("kappa*, " + grp + "_krat (" + table + ")").meaning(which + ": stiffness ratio kn/ks."));
    add(B("material." + grp + "_fric", K::Float).def("0.0").range(nonneg()).symbol("mu, " + grp + "_fric (" + table + ")").meaning(which + ": friction coefficient."));
  }
  add(B("material.cbm_igap", K::Float).def("0.0").range(nonneg()).units("m").symbol("g_i, cbm_igap (Table 3)").meaning("Installation gap: contact bonds join grains whose surface gap is at most g_i."));
  add(B("material.cbm_tens_m", K::Float).def("0.0").range(nonneg()).units("Pa").symbol("(T_sigma)_m, cbm_tens_m (Table 3)").meaning("Tensile strength (stress), mean; the bond's tensile force strength is T_sigma A, A = pi R_min^2 (3D), 2 R_min (2D)."));
  add(B("material.cbm_tens_sd", K::Float).def("0.0").range(nonneg()).units("Pa").symbol("(T_sigma)_sd, cbm_tens_sd (Table 3)").meaning("Tensile strength, standard deviation (normal distribution, negative draws redrawn)."));
  add(B("material.cbm_shears_m", K::Float).def("0.0").range(nonneg()).units("Pa").symbol("(S_sigma)_m, cbm_shears_m (Table 3)").meaning("Shear strength (stress), mean; force strength S_sigma A."));
  add(B("material.cbm_shears_sd", K::Float).def("0.0").range(nonneg()).units("Pa").symbol("(S_sigma)_sd, cbm_shears_sd (Table 3)").meaning("Shear strength, standard deviation."));
  add(B("material.pbm_igap", K::Float).def("0.0").range(nonneg()).units("m").symbol("g_i, pbm_igap (Table 4)").meaning("Installation gap."));
  add(B("material.pbm_rmul", K::Float).def("1.0").range(positive()).symbol("lambda_bar, pbm_rmul (Table 4)").meaning("Radius multiplier: bond radius R_bar = lambda_bar min(R_1, R_2)."));
  add(B("material.pbm_bemod", K::Float).def("0.0").range(nonneg()).units("Pa").symbol("E_bar*, pbm_bemod (Table 4)").meaning("Bond effective modulus: kn_bar = E_bar* / (R_1 + R_2)."));
  add(B("material.pbm_bkrat", K::Float).def("1.0").range(nonneg()).symbol("kappa_bar*, pbm_bkrat (Table 4)").meaning("Bond stiffness ratio kn_bar / ks_bar."));
  add(B("material.pbm_mcf", K::Float).def("0.0").range(closed(0, 1)).symbol("beta_bar, pbm_mcf (Table 4)").meaning("Moment-contribution factor of the peripheral stresses."));
  add(B("material.pbm_ten_m", K::Float).def("0.0").range(nonneg()).units("Pa").symbol("(sigma_c)_m, pbm_ten_m (Table 4)").meaning("Tensile strength, mean."));
  add(B("material.pbm_ten_sd", K::Float).def("0.0").range(nonneg()).units("Pa").symbol("(sigma_c)_sd, pbm_ten_sd (Table 4)").meaning("Tensile strength, standard deviation."));
  add(B("material.pbm_coh_m", K::Float).def("0.0").range(nonneg()).units("Pa").symbol("(c)_m, pbm_coh_m (Table 4)").meaning("Cohesion, mean; shear strength c - sigma tan(phi)."));
  add(B("material.pbm_coh_sd", K::Float).def("0.0").range(nonneg()).units("Pa").symbol("(c)_sd, pbm_coh_sd (Table 4)").meaning("Cohesion, standard deviation."));
  add(B("material.pbm_fa", K::Float).def("0.0").range(half_open(0, 90)).units("degrees").symbol("phi_bar, pbm_fa (Table 4)").meaning("Friction angle."));
  add(B("material.sbm_igap", K::Float).def("0.0").range(nonneg()).units("m").symbol("g_i, sbm_igap (Table 5)").meaning("Installation gap."));
  add(B("material.sbm_rmul", K::Float).def("1.0").range(positive()).symbol("lambda, sbm_rmul (Table 5)").meaning("Radius multiplier of the bond cross-section."));
  add(B("material.sbm_emod", K::Float).def("0.0").range(nonneg()).units("Pa").symbol("E*, sbm_emod (Table 5)").meaning("Effective modulus: kn = E* / (R_1 + R_2) (stress/length), bonded and unbonded."));
  add(B("material.sbm_krat", K::Float).def("0.0").range(nonneg()).symbol("kappa*, sbm_krat (Table 5)").meaning("Stiffness ratio kn/ks."));
  add(B("material.sbm_mcf", K::Float).def("0.0").range(closed(0, 1)).symbol("beta, sbm_mcf (Table 5)").meaning("Moment-contribution factor."));
  add(B("material.sbm_ten_m", K::Float).def("0.0").range(nonneg()).units("Pa").symbol("(sigma_c)_m, sbm_ten_m (Table 5)").meaning("Tensile strength, mean."));
  add(B("material.sbm_ten_sd", K::Float).def("0.0").range(nonneg()).units("Pa").symbol("(sigma_c)_sd, sbm_ten_sd (Table 5)").meaning("Tensile strength, standard deviation."));
  add(B("material.sbm_coh_m", K::Float).def("0.0").range(nonneg()).units("Pa").symbol("(c)_m, sbm_coh_m (Table 5)").meaning("Cohesion, mean."));
  add(B("material.sbm_coh_sd", K::Float).def("0.0").range(nonneg()).units("Pa").symbol("(c)_sd, sbm_coh_sd (Table 5)").meaning("Cohesion, standard deviation."));
  add(B("material.sbm_fa", K::Float).def("0.0").range(half_open(0, 90)).units("degrees").symbol("phi, sbm_fa (Table 5)").meaning("Friction angle."));
  add(B("material.sbm_soft", K::Float).def("0.0").range(nonneg()).symbol("zeta, sbm_soft (Table 5)").meaning("Softening factor (0: no softening): past sigma_c the carried stress falls with slope -kn/zeta."));
  add(B("material.sbm_cut", K::Float).def("0.0").range(closed(0, 1)).symbol("gamma, sbm_cut (Table 5)").meaning("Strength-reduction factor: the bond breaks when the softened stress reaches gamma sigma_c (0: full softening, 1: none)."));
  add(B("material.sbm_fric", K::Float).def("0.0").range(nonneg()).symbol("mu, sbm_fric (Table 5)").meaning("Friction coefficient when unbonded."));
  add(B("material.sbm_bmul", K::Float).def("0.0").range(nonneg()).symbol("lambda_b, sbm_bmul (Table 5)").meaning("Bending-friction multiplier when unbonded: |M_b| <= lambda_b mu R Fn."));
  add(B("material.sbm_tmul", K::Float).def("0.0").range(nonneg()).symbol("lambda_t, sbm_tmul (Table 5)").meaning("Twisting-friction multiplier when unbonded: |M_t| <= lambda_t mu R Fn."));

  add(B("material.fjm_igap", K::Float).def("0.0").range(nonneg()).units("m").symbol("g_i, fjm_igap (flat-jointed table)").meaning("Installation gap: flat joints join grains whose surface gap is at most g_i."));
  add(B("material.fjm_B_frac", K::Float).range(closed(0, 1)).symbol("phi_B, fjm_B_frac").meaning("Bonded fraction of the flat-jointed interfaces. Required for cm_matType = 4."));
  add(B("material.fjm_G_frac", K::Float).range(closed(0, 1)).symbol("phi_G, fjm_G_frac").meaning("Gapped fraction; the slit fraction is phi_S = 1 - phi_B - phi_G, so phi_B + phi_G <= 1. Required for cm_matType = 4."));
  add(B("material.fjm_G_m", K::Float).def("0.0").range(nonneg()).units("m").symbol("(g_o)_m, fjm_G_m").meaning("Initial surface gap of the gapped interfaces, mean."));
  add(B("material.fjm_G_sd", K::Float).def("0.0").range(nonneg()).units("m").symbol("(g_o)_sd, fjm_G_sd").meaning("Initial surface gap, standard deviation (normal, negative draws redrawn)."));
  add(B("material.fjm_Nr", K::Int).def("2").range(at_least(1)).symbol("N_r, fjm_Nr").meaning("Elements in the radial direction (2D: the number of elements)."));
  add(B("material.fjm_Nal", K::Int).def("4").range(at_least(3)).symbol("N_alpha, fjm_Nal").meaning("Elements in the circumferential direction (3D only)."));
  add(B("material.fjm_rmulCode", K::Int).def("0").range(closed(0, 1)).symbol("C_lambda, fjm_rmulCode")
          .meaning("Radius-multiplier code: 0 every interface has R = lambda_rho min(R_1, R_2); 1 the same, reduced at the "
                   "interfaces whose faces would overlap another face of their grain, so that the microstructure is valid."));
  add(B("material.fjm_rmulVal", K::Float).def("1.0").range(positive()).symbol("lambda_rho, fjm_rmulVal").meaning("Radius multiplier."));
  add(B("material.fjm_emod", K::Float).def("0.0").range(nonneg()).units("Pa").symbol("E*, fjm_emod").meaning("Effective modulus: element springs kn = E* / (R_1 + R_2) (stress/length); also the packing contacts' modulus."));
  add(B("material.fjm_krat", K::Float).def("0.0").range(nonneg()).symbol("kappa*, fjm_krat").meaning("Stiffness ratio kn/ks."));
  add(B("material.fjm_fric", K::Float).def("0.0").range(nonneg()).symbol("mu, fjm_fric").meaning("Friction coefficient of unbonded elements."));
  add(B("material.fjm_ten_m", K::Float).def("0.0").range(nonneg()).units("Pa").symbol("(sigma_c)_m, fjm_ten_m").meaning("Tensile strength, mean (drawn per interface)."));
  add(B("material.fjm_ten_sd", K::Float).def("0.0").range(nonneg()).units("Pa").symbol("(sigma_c)_sd, fjm_ten_sd").meaning("Tensile strength, standard deviation."));
  add(B("material.fjm_coh_m", K::Float).def("0.0").range(nonneg()).units("Pa").symbol("(c)_m, fjm_coh_m").meaning("Cohesion, mean."));
  add(B("material.fjm_coh_sd", K::Float).def("0.0").range(nonneg()).units("Pa").symbol("(c)_sd, fjm_coh_sd").meaning("Cohesion, standard deviation."));
  add(B("material.fjm_fa", K::Float).def("0.0").range(half_open(0, 90)).units("degrees").symbol("phi, fjm_fa").meaning("Friction angle of the bonded elements' shear strength c - sigma tan(phi)."));

  add(B("vessel", K::Table).meaning("The material vessel (seed 000, Table 6). Required with [material]."));
  add(B("vessel.mv_type", K::Int).def("0").range(closed(0, 1)).symbol("T_v, mv_type (Table 6)").meaning("Vessel-type code: 0 physical (walls), 1 periodic (a brick that tiles space)."));
  add(B("vessel.mv_shape", K::Int).def("0").range(closed(0, 2)).symbol("S_v, mv_shape (Table 6)")
          .meaning("Vessel-shape code: 0 rectangular cuboid, 1 cylinder (axis z), 2 sphere. 2D and periodic: 0."));
  add(B("vessel.mv_H", K::Float).req().range(positive()).units("m").symbol("H, mv_H (Table 6)").meaning("Height (along z in 3D, y in 2D); the sphere's diameter."));
  add(B("vessel.mv_W", K::Float).range(positive()).units("m").symbol("W, mv_W (Table 6)").meaning("Width (along x); the cylinder's diameter. Required except for the sphere."));
  add(B("vessel.mv_D", K::Float).range(positive()).units("m").symbol("D, mv_D (Table 6)").meaning("Depth (along y), 3D cuboid only (2D: D = 1)."));
  add(B("vessel.mv_expandFac", K::Float).def("1.2").range(at_least(1)).symbol("alpha, mv_expandFac (Table 6)").meaning("Expansion factor of the physical vessel: the cylinder wall extends alpha H so the platens stay inside it."));
  add(B("vessel.mv_insetLFac", K::Float).def("0.8").range(open_closed(0, 1)).symbol("alpha_l, mv_insetLFac (Table 6)").meaning("Inset factor of the measurement region along the height."));
  add(B("vessel.mv_insetDFac", K::Float).def("0.8").range(open_closed(0, 1)).symbol("alpha_d, mv_insetDFac (Table 6)").meaning("Inset factor of the measurement region across (width, depth, diameter)."));
  add(B("vessel.mv_emod", K::Float).range(positive()).units("Pa").symbol("E_v*, mv_emod (Table 6)").meaning("Effective modulus of the physical vessel's (frictionless, linear) walls. Required for a physical vessel."));
  add(B("vessel.installed_stress", K::Vector).range({-kInf, 0.0, false, true}).units("Pa")
          .meaning("Periodic vessel packed by boundary contraction: the stress installed in the brick, {S_xx, S_yy(, S_zz)}, "
                   "tension positive (each < 0), instead of P_m on every axis (seed 000: 'a brick that tiles space, optionally "
                   "with an installed stress'). packing.pk_Pm must then be its mean pressure."));
  add(B("vessel.keep", K::Bool).def("false").meaning("Keep the (smoothed) walls around a bonded specimen after genesis; the linear material always keeps them."));

  add(B("specimen", K::Table).meaning("The specimen a lab test loads: a specimen file written by material genesis, or a genesis scenario to run first, optionally carved out of that block. Required with [compression], [diametral] and [tension]."));
  add(B("specimen.file", K::String).meaning("Specimen file (<cm_matNameSAV>.specimen.json), relative to this scenario's folder."));
  add(B("specimen.genesis", K::String).meaning("Material-genesis scenario, relative to this scenario's folder, run first into <out>/genesis; its specimen is tested."));
  add(B("specimen.carve", K::Choice).def("\"none\"").choices({"none", "cuboid", "cylinder", "rectangle", "disk"})
          .meaning("Carve the specimen out of the material block (seed 000, Table 12: \"carved out of a material block\"): the grains whose centres lie outside the shape are removed with their interfaces. 3D: cuboid or cylinder (axis z); 2D: rectangle or disk. docs/lab/specimens.md."));
  add(B("specimen.carve_H", K::Float).range(positive()).units("m").meaning("Carved height (along z in 3D, y in 2D); not for a disk."));
  add(B("specimen.carve_W", K::Float).range(positive()).units("m").meaning("Carved width (along x); the cylinder's or disk's diameter. Required to carve."));
  add(B("specimen.carve_D", K::Float).range(positive()).units("m").meaning("Carved depth (along y), cuboid only."));
  add(B("specimen.carve_center", K::Vector).units("m").meaning("Centre of the carved shape; default the centre of the block's grain extents."));
  add(B("compression", K::Table).meaning("Compression test (seed 000, Table 10) of the specimen: platens along the height, radial walls per ct_testType. docs/lab/compression.md."));
  add(B("compression.ct_testType", K::Int).def("1").range(closed(0, 2)).symbol("T_t, ct_testType (Table 10)").meaning("Test type: 0 confined (radial walls servo-controlled to P_c), 1 unconfined (no radial walls), 2 uniaxial strain (radial walls fixed)."));
  add(B("compression.ct_Pc", K::Float).range(positive()).units("Pa").symbol("P_c, ct_Pc (Table 10)").meaning("Confining pressure (compression positive). Required for ct_testType = 0."));
  add(B("compression.ct_eRate", K::Float).req().range(positive()).units("1/s").symbol("eps_dot_a, ct_eRate (Table 10)").meaning("Axial strain rate; each platen moves at 0.5 eps_dot h_0. Must be slow enough for a quasi-static response."));
  add(B("compression.ct_loadCode", K::Int).def("0").range(closed(0, 1)).symbol("C_l, ct_loadCode (Table 10)").meaning("Loading phase: 0 a single stage to alpha of the peak; 1 the stages of ct_stages."));
  add(B("compression.ct_loadFac", K::Float).def("0.9").range({0.0, 1.0, true, true}).symbol("alpha, ct_loadFac (Table 10)").meaning("Load-termination factor: a single stage ends when |sigma_d| <= alpha |sigma_d|_max after the peak."));
  add(B("compression.ct_PTol", K::Float).def("1e-2").range(positive()).symbol("eps_P, ct_PTol (Table 10)").meaning("Pressure tolerance of the seating phase."));
  add(B("compression.ct_ARatLimit", K::Float).def("1e-5").range(positive()).symbol("eps_lim, ct_ARatLimit (Table 10)").meaning("Equilibrium-ratio limit of the seating phase."));
  add(B("compression.ct_stepLimit", K::Int).def("2000000").range(at_least(1)).symbol("n_lim, ct_stepLimit (Table 10)").meaning("Step limit of the seating phase."));
  add(B("compression.ct_vLimit", K::Float).range(positive()).units("m/s").symbol("v_lim, ct_vLimit (Table 10)").meaning("Servo velocity limit; default 10 H eps_dot."));
  add(B("compression.ct_stages", K::FloatList).units("1").meaning("Multi-stage loading (ct_loadCode = 1): axial-strain increments, positive loading and negative unloading; the first unloading stage gives the resilient modulus."));
  add(B("compression.max_strain", K::Float).def("0.05").range(positive()).meaning("Axial strain at which the loading stops whatever happens (grainlab's guard)."));
  add(B("diametral", K::Table).meaning("Diametral-compression (Brazilian) test (seed 000, Table 11): a disk (2D) or a disk-shaped cylinder (3D, axis z) between two platens closing along y; sigma_t = 2 F_max / (pi D t). docs/lab/diametral.md."));
  add(B("diametral.dc_w", K::Float).range(positive()).units("m").symbol("w, dc_w (Table 11)").meaning("Platen width (along x); default: wide enough to cover the specimen (1.2 D)."));
  add(B("diametral.dc_d", K::Float).range(positive()).units("m").symbol("d, dc_d (Table 11)").meaning("Platen depth (along z, 3D; 2D: d = 1); default: the specimen's thickness plus 20%."));
  add(B("diametral.dc_g0", K::Float).range(positive()).units("m").symbol("g_0, dc_g0 (Table 11)").meaning("Initial platen gap; default (and at most) the specimen's extent along y: the platens start touching it."));
  add(B("diametral.dc_emod", K::Float).range(positive()).units("Pa").symbol("E_p*, dc_emod (Table 11)").meaning("Platen effective modulus (linear grain-platen contacts); default the vessel's mv_emod."));
  add(B("diametral.dc_eRate", K::Float).req().range(positive()).units("1/s").symbol("eps_dot_a, dc_eRate (Table 11)").meaning("Axial strain rate; each platen moves at 0.5 eps_dot g_0."));
  add(B("diametral.dc_loadCode", K::Int).def("0").range(closed(0, 1)).symbol("C_l, dc_loadCode (Table 11)").meaning("Loading phase: 0 a single stage to alpha of the peak force; 1 the stages of dc_stages."));
  add(B("diametral.dc_loadFac", K::Float).def("0.9").range({0.0, 1.0, true, true}).symbol("alpha, dc_loadFac (Table 11)").meaning("Load-termination factor: a single stage ends when |F_a| <= alpha |F_a|_max after the peak."));
  add(B("diametral.dc_ARatLimit", K::Float).def("1e-5").range(positive()).symbol("eps_lim, dc_ARatLimit (Table 11)").meaning("Equilibrium-ratio limit of the seating phase (platens brought to touch, specimen at rest)."));
  add(B("diametral.dc_stepLimit", K::Int).def("2000000").range(at_least(1)).symbol("n_lim, dc_stepLimit (Table 11)").meaning("Step limit of the seating phase."));
  add(B("diametral.dc_stages", K::FloatList).units("1").meaning("Multi-stage loading (dc_loadCode = 1): axial-strain increments (platen closure over g_0), negative unloading."));
  add(B("diametral.max_strain", K::Float).def("0.05").range(positive()).meaning("Axial strain (platen closure over g_0) at which the loading stops whatever happens (grainlab's guard)."));
  add(B("tension", K::Table).meaning("Direct-tension test (seed 000, Table 12): the grains within t_g of each end along the height are gripped and pulled apart; the stress is measurement-based. docs/lab/tension.md."));
  add(B("tension.tt_tg", K::Float).range(positive()).units("m").symbol("t_g, tt_tg (Table 12)").meaning("Grip thickness; default 0.1 H."));
  add(B("tension.tt_eRate", K::Float).req().range(positive()).units("1/s").symbol("eps_dot_a, tt_eRate (Table 12)").meaning("Axial strain rate; each grip moves at 0.5 eps_dot h_0."));
  add(B("tension.tt_loadCode", K::Int).def("0").range(closed(0, 1)).symbol("C_l, tt_loadCode (Table 12)").meaning("Loading phase: 0 a single stage to alpha of the peak; 1 the stages of tt_stages."));
  add(B("tension.tt_loadFac", K::Float).def("0.9").range({0.0, 1.0, true, true}).symbol("alpha, tt_loadFac (Table 12)").meaning("Load-termination factor: a single stage ends when |sigma_a^m| <= alpha |sigma_a^m|_max after the peak."));
  add(B("tension.tt_stages", K::FloatList).units("1").meaning("Multi-stage loading (tt_loadCode = 1): axial-strain increments, positive extension and negative return."));
  add(B("tension.max_strain", K::Float).def("0.02").range(positive()).meaning("Axial strain at which the loading stops whatever happens (grainlab's guard)."));

  add(B("packing", K::Table).meaning("The packing phase (seed 000, Table 7). Required with [material]."));
  add(B("packing.pk_seed", K::Int).def("10000").range(closed(10000, 1e15)).symbol("S_RN, pk_seed (Table 7)").meaning("Seed of the random-number generator (grain cloud and bond strengths)."));
  add(B("packing.pk_Pm", K::Float).req().range(positive()).units("Pa").symbol("P_m, pk_Pm (Table 7)").meaning("Material pressure."));
  add(B("packing.pk_PTol", K::Float).def("1e-2").range(positive()).symbol("eps_P, pk_PTol (Table 7)").meaning("Pressure tolerance: |P - P_m| / P_m <= eps_P (boundary contraction: every axis)."));
  add(B("packing.pk_ARatLimit", K::Float).def("8e-3").range(positive()).symbol("eps_lim, pk_ARatLimit (Table 7)").meaning("Equilibrium-ratio limit: mean unbalanced force over mean contact force."));
  add(B("packing.pk_stepLimit", K::Int).def("25000").range(at_least(1)).symbol("n_lim, pk_stepLimit (Table 7)").meaning("Step limit of each equilibrium cycle (rearrangement, contraction, each grain-scaling iteration)."));
  add(B("packing.pk_procCode", K::Int).def("0").range(closed(0, 1)).symbol("C_p, pk_procCode (Table 7)").meaning("Packing procedure: 0 boundary contraction, 1 grain scaling."));
  add(B("packing.pk_nc", K::Float).range({0.0, 1.0, true, true}).symbol("n_c, pk_nc (Table 7)")
          .meaning("Grain-cloud porosity. Default 0.58 (3D) / 0.25 (2D) for boundary contraction, 0.35 (3D) / 0.08 (2D) for grain scaling."));
  add(B("packing.pk_fricCA", K::Float).def("0.0").range(nonneg()).symbol("mu_CA, pk_fricCA (Table 7)").meaning("Material friction coefficient during confinement (boundary contraction): 0 dense, mu loose."));
  add(B("packing.pk_vLimit", K::Float).range(positive()).units("m/s").symbol("v_lim, pk_vLimit (Table 7)").meaning("Servo velocity limit (boundary contraction; required there)."));
  return s;
}

}  // namespace

const std::vector<KeyDef>& scenario_schema() {
  static const std::vector<KeyDef> schema = make_schema();
  return schema;
}

const KeyDef* find_key(const std::string& path) {
  static const std::unordered_map<std::string, const KeyDef*> index = [] {
    std::unordered_map<std::string, const KeyDef*> m;
    for (const KeyDef& d : scenario_schema()) m.emplace(d.path, &d);
    return m;
  }();
  const auto it = index.find(path);
  return it == index.end() ? nullptr : it->second;
}

const std::vector<const KeyDef*>& required_keys(const std::string& parent) {
  static const std::unordered_map<std::string, std::vector<const KeyDef*>> by_parent = [] {
    std::unordered_map<std::string, std::vector<const KeyDef*>> m;
    for (const KeyDef& d : scenario_schema())
      if (d.required) m[d.parent()].push_back(&d);
    return m;
  }();
  static const std::vector<const KeyDef*> none;
  const auto it = by_parent.find(parent);
  return it == by_parent.end() ? none : it->second;
}

std::size_t edit_distance(const std::string& a, const std::string& b) {
  std::vector<std::size_t> prev(b.size() + 1), cur(b.size() + 1);
  for (std::size_t j = 0; j <= b.size(); ++j) prev[j] = j;
  for (std::size_t i = 1; i <= a.size(); ++i) {
    cur[0] = i;
    for (std::size_t j = 1; j <= b.size(); ++j) {
      const std::size_t sub = prev[j - 1] + (a[i - 1] == b[j - 1] ? 0 : 1);
      cur[j] = std::min({prev[j] + 1, cur[j - 1] + 1, sub});
    }
    std::swap(prev, cur);
  }
  return prev[b.size()];
}

static std::string md_escape(const std::string& s) {
  std::string out;
  for (char c : s) {
    if (c == '|') out += "\\|";
    else out += c;
  }
  return out;
}

std::string scenario_reference_markdown() {
  std::string md;
  md += "# Scenario reference\n\n";
  md += "<!-- Generated by `build/grainlab docs scenario-reference` from the schema in src/io/schema.cpp;\n"
        "     a test checks that this file matches it. Edit the schema, not this file. -->\n\n";
  md += "A scenario is a TOML file. Every key grainlab reads is listed here, with its type, the values "
        "allowed, its default and the seed symbol it implements. A key not listed is an error, and so is a "
        "value of the wrong type or out of range: `grainlab check FILE` reports every problem at once, "
        "with the file, line, key and value, and exits with status 2.\n\n";
  md += "Vectors have as many components as the scenario's dimension (2 or 3), except where a key says "
        "three. Defaults written with three components drop the last one in 2D. Any key can be overridden on "
        "the command line with `--set key=value` (value in TOML syntax; an element of an array of tables is "
        "`walls[2].velocity`, 1-based).\n\n";
  md += "A scenario file is at most 16 MiB (many particles belong in a specimen file); a key, dotted or in a "
        "table header, has at most 32 parts; arrays, inline tables and headers nest at most 32 deep. These are "
        "checked before the file is parsed (src/io/toml_text.hpp).\n\n";
  // Sections in schema order.
  std::vector<std::string> sections;
  for (const KeyDef& d : scenario_schema()) {
    if (d.kind == KeyKind::Table || d.kind == KeyKind::TableArray) sections.push_back(d.path);
  }
  for (const std::string& sec : sections) {
    const KeyDef* sd = find_key(sec);
    const bool array = sd->kind == KeyKind::TableArray;
    md += fmt::format("## `{}`\n\n", array ? "[[" + sec + "]]" : "[" + sec + "]");
    md += sd->meaning + (sd->required ? " Required." : " Optional.") + "\n\n";
    md += "| key | type | allowed | default | units | seed symbol | meaning |\n";
    md += "| --- | --- | --- | --- | --- | --- | --- |\n";
    const std::string parent = array ? sec + "[]" : sec;
    for (const KeyDef& d : scenario_schema()) {
      if (d.parent() != parent || d.kind == KeyKind::Table || d.kind == KeyKind::TableArray) continue;
      const std::string def = d.required ? "required" : (d.default_toml.empty() ? "—" : "`" + d.default_toml + "`");
      const std::string allowed = d.allowed_text().empty() ? "" : md_escape(d.allowed_text());
      md += fmt::format("| `{}` | {} | {} | {} | {} | {} | {} |\n", d.leaf(), d.kind_text(), allowed, md_escape(def),
                        d.units, md_escape(d.symbol), md_escape(d.meaning));
    }
    md += "\n";
  }
  return md;
}

}  // namespace grainlab
