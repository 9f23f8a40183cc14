#pragma once
// A bonded rock (or granular) material and how to make it: the parameters of seed 000's
// Tables 1-7 with the seed's names (cm_*, lnm_*, cbm_*, pbm_*, sbm_*, mv_*, pk_*), as the
// scenario parser fills them (docs/genesis/material_genesis.md). Plain data.
#include <cstdint>
#include <string>
#include <vector>

#include "core/types.hpp"
#include "physics/interface_law.hpp"

namespace grainlab {

enum class MaterialType { Linear = 0, ContactBonded = 1, ParallelBonded = 2, SoftBonded = 3, FlatJointed = 4 };
const char* material_type_name(MaterialType t);

struct SizeDistribution {
  int type = 0;        // T_SD, cm_typeSD: 0 uniform, 1 gaussian
  Real d_lo = 0.0;     // D_l, cm_Dlo (m)
  Real d_up = 0.0;     // D_u, cm_Dup (m)
  Real vfrac = 1.0;    // phi, cm_Vfrac
};

// A strength drawn per bond from a normal distribution (mean, standard deviation), redrawn while
// negative (Pa).
struct StrengthDist {
  Real mean = 0.0, sd = 0.0;
};

struct MaterialSpec {
  // Common group (Table 1).
  std::string name = "PFCmat";      // N_mt, cm_matName
  std::string name_sav = "PFCmat";  // N_ms, cm_matNameSAV
  MaterialType type = MaterialType::Linear;  // T_m, cm_matType
  Real local_damping = 0.0;         // alpha, cm_localDampFac
  int density_code = 0;             // C_rho, cm_densityCode: 0 grain, 1 bulk
  Real density = 0.0;               // rho_v, cm_densityVal (kg/m^3)
  std::vector<SizeDistribution> gsd;  // n_SD distributions
  Real d_mult = 1.0;                // D_mult, cm_Dmult

  // Linear material group (lnm_*): grain-grain contacts that form after finalization (and, for
  // the soft-bonded material, during packing).
  LinearGroup lnm;
  // The material's own linear group (cbm_/pbm_ emod, krat, fric): bonded contacts and packing.
  LinearGroup linear;
  Real igap = 0.0;                  // g_i, installation gap (m)

  // Contact bond (Table 3).
  StrengthDist cb_tens, cb_shear;   // T_sigma, S_sigma (Pa)
  // Parallel bond (Table 4): rmul, bemod, bkrat, mcf, tan_fa; strengths.
  Real pb_rmul = 1.0, pb_bemod = 0.0, pb_bkrat = 1.0, pb_mcf = 0.0, pb_fa = 0.0;  // pb_fa in degrees
  StrengthDist pb_ten, pb_coh;
  // Soft bond (Table 5).
  Real sb_rmul = 1.0, sb_emod = 0.0, sb_krat = 0.0, sb_mcf = 0.0, sb_fa = 0.0, sb_soft = 0.0, sb_cut = 0.0;
  Real sb_fric = 0.0, sb_bmul = 0.0, sb_tmul = 0.0;
  StrengthDist sb_ten, sb_coh;
  // Flat joint (the flat-jointed material's table): fractions, gap distribution, elements, radius.
  Real fj_B = 0.0, fj_G = 0.0;      // phi_B, phi_G (phi_S = 1 - phi_B - phi_G)
  StrengthDist fj_gap;              // (g_o)_{m,sd} (m)
  int fj_nr = 2, fj_nal = 4;        // N_r, N_alpha
  int fj_rmul_code = 0;             // C_lambda
  Real fj_rmul = 1.0;               // lambda_rho
  StrengthDist fj_ten, fj_coh;      // sigma_c, c (Pa)
  Real fj_fa = 0.0;                 // phi (degrees)
};

struct VesselSpec {
  int type = 0;          // T_v, mv_type: 0 physical, 1 periodic
  int shape = 0;         // S_v, mv_shape: 0 rectangular cuboid (2D: rectangle), 1 cylinder, 2 sphere
  Real H = 0.0, W = 0.0, D = 0.0;  // mv_H, mv_W, mv_D (m); 2D: D = 1
  Real expand = 1.2;     // alpha, mv_expandFac
  Real inset_l = 0.8, inset_d = 0.8;  // {alpha_l, alpha_d}, mv_inset{L,D}Fac
  Real emod = 0.0;       // E_v*, mv_emod (Pa)
  bool installed = false;  // periodic vessel: an installed (anisotropic) stress instead of P_m on every axis
  Vec3 installed_stress = Vec3::Zero();  // {S_xx, S_yy, S_zz}, tension positive (Pa)
};

struct PackingSpec {
  std::uint64_t seed = 10000;  // S_RN, pk_seed
  Real Pm = 0.0;               // P_m, pk_Pm (Pa)
  Real PTol = 1e-2;            // eps_P, pk_PTol
  Real ratio_limit = 8e-3;     // eps_lim, pk_ARatLimit
  std::int64_t step_limit = 25000;  // n_lim, pk_stepLimit
  int proc = 0;                // C_p, pk_procCode: 0 boundary contraction, 1 grain scaling
  Real nc = 0.0;               // n_c, pk_nc (grain-cloud porosity)
  Real fric_ca = 0.0;          // mu_CA, pk_fricCA
  Real v_limit = 0.0;          // v_lim, pk_vLimit (m/s)
};

struct GenesisSpec {
  MaterialSpec material;
  VesselSpec vessel;
  PackingSpec packing;
  Real safety = 0.2;           // time step = safety x critical estimate
  bool keep_vessel = false;    // keep the walls of a bonded specimen (the linear material always keeps them)
};

}  // namespace grainlab
