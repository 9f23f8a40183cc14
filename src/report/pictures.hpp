#pragma once
// Specimen pictures drawn from a run's snapshots (docs/report.md): 2D specimens as they are, 3D
// specimens as the slab cut by the plane through the centre normal to y (x across, the loading
// axis z up; for a Brazilian disk, whose axis is z, the plane normal to z) and as the projection
// of every crack onto that plane. Grains, bonds, contact force
// chains, walls, and cracks as segments (2D) or disks (3D) coloured by failure mode (red tensile,
// blue shear) with their thickness the gap they opened (seed 000, Figures 17-18); grains may be
// coloured by broken or plastically activated bonds (seed 001, Figures 8, 10) and broken bonds by
// crack cluster (Figure 11).
#include <optional>
#include <string>
#include <vector>

#include "io/vtu_read.hpp"

namespace grainlab {

// The blocks of one time of a snapshot series (absent blocks are empty names).
struct SnapshotFiles {
  double time = 0;
  std::string particles, interactions, bonds, walls, breaks, cracks;
};
// The times of snapshots/series.pvd in order (empty when there is no series).
std::vector<SnapshotFiles> snapshot_series(const std::string& snapshots_dir);

struct SpecimenState {
  int dim = 3;
  // The picture's axes: u across, v up, n the slab normal (3D). 2D: x, y (n = z).
  int u = 0, v = 2, n = 1;
  double time = 0;
  VtuGrid particles, interactions, bonds, walls, breaks, cracks;
  // 3D: the slab normal (0, 1, 2), the other two axes in order across and up; 2D: x, y.
  void set_view(int dimension, int normal) {
    dim = dimension;
    if (dim == 2) normal = 2;
    n = normal;
    u = normal == 0 ? 1 : 0;
    v = normal == 2 ? 1 : 2;
  }
  double pu(const double* p) const { return dim == 2 ? p[0] : p[u]; }
  double pv(const double* p) const { return dim == 2 ? p[1] : p[v]; }
};
// bonds = false skips the bonds block (a spring network's, which its pictures do not draw).
SpecimenState load_snapshot(const std::string& snapshots_dir, const SnapshotFiles& files, int dim, bool bonds = true);

// What the grains' colour shows.
enum class GrainColor {
  Plain,          // grey (binder lighter than grains when the particles have types)
  CrackCount,     // number of cracks (broken interfaces) at the grain, from the cracks block
  BrokenBonds,    // the particles' broken_bonds (spring network)
  StretchedBonds  // the particles' stretched_bonds: plastically activated (spring network)
};

// The region drawn, in picture coordinates (u across, v up: x, y in 2D; x, z in 3D).
struct Frame {
  double u0 = 0, u1 = 1, v0 = 0, v1 = 1;
};
// The grains' extent (with a margin of 4%) of one or more states, so that pictures side by side
// share their scale.
Frame picture_frame(const std::vector<const SpecimenState*>& states);

struct PictureOptions {
  std::string title, id;
  GrainColor color = GrainColor::Plain;
  bool bonds = true;           // bonded interfaces as lines between the centres
  bool force_chains = true;    // contact lines, width by normal force (when no bond is drawn)
  bool cracks = true;          // cracks (cracks block) by mode, thickness by gap
  bool crack_clusters = false; // broken bonds (breaks block) as points coloured by crack
  double width_px = 520;
};

// The picture as an <svg> element (a figure file when written alone). `note` receives what was
// left out (e.g. lines beyond the drawing limit), if not null.
std::string specimen_svg(const SpecimenState& s, const Frame& f, const PictureOptions& opt, std::string* note = nullptr);
// 3D: every crack projected onto the picture plane over the specimen's silhouette, by mode.
std::string crack_projection_svg(const SpecimenState& s, const Frame& f, const std::string& title, const std::string& id,
                                 double width_px = 520);

struct VoidStats;
// The labelled voids of a void analysis (VoidStats with labels) as an image in an <svg>: grains
// grey, each void its own colour, screened voids black, percolating ones dark grey; 3D: the
// middle layer of cells normal to z. At most max_px pixels on the longer side (nearest cell).
std::string void_labels_svg(const VoidStats& st, int dim, const std::string& title, const std::string& id, int max_px = 800);

// A soft-grain compaction state (snapshots/grains_<k>.vtu: triangles with the cell arrays
// sigma_yy_over_E_star and grain) drawn as seed 002's Figure 3: the periodic cell, every grain
// filled by its area-weighted mean |sigma_yy| / E* on the scale [0, s_max] (viridis; s_max <= 0:
// the largest grain's, at least 1e-3), voids white. Elements outside the cell are drawn at their
// periodic images inside it.
std::string grain_stress_svg(const VtuGrid& grid, double Lx, double Ly, double s_max, const std::string& title, const std::string& id,
                             int px = 360);

// Counts behind a picture, for the report's captions and the tests.
struct PictureCounts {
  std::size_t grains = 0, bonds = 0, contacts = 0, cracks = 0, tensile = 0, shear = 0, breaks = 0, clusters = 0;
  double max_gap = 0;  // widest crack opening (m)
};
PictureCounts picture_counts(const SpecimenState& s);

}  // namespace grainlab
