#include "analysis/voids.hpp"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <limits>

#include "core/error.hpp"

namespace grainlab {

namespace {

std::vector<std::array<int, 3>> neighbour_offsets(int dim, int connectivity) {
  std::vector<std::array<int, 3>> off;
  const int zr = dim == 3 ? 1 : 0;
  for (int dz = -zr; dz <= zr; ++dz)
    for (int dy = -1; dy <= 1; ++dy)
      for (int dx = -1; dx <= 1; ++dx) {
        const int nonzero = (dx != 0) + (dy != 0) + (dz != 0);
        if (nonzero == 0) continue;
        const bool full = (dim == 2 && connectivity == 8) || (dim == 3 && connectivity == 26);
        if (!full && nonzero > 1) continue;
        off.push_back({dx, dy, dz});
      }
  return off;
}

}  // namespace

std::vector<std::uint8_t> rasterise_grains(const std::vector<Vec3>& centres, const std::vector<Real>& radii,
                                           const Box& box, int dim, const std::array<int, 3>& n) {
  const Vec3 L = box.length();
  Vec3 h = Vec3::Ones();
  for (int a = 0; a < dim; ++a) h[a] = L[a] / n[a];
  const std::size_t cells = static_cast<std::size_t>(n[0]) * n[1] * n[2];
  std::vector<std::uint8_t> solid(cells, 0);
  for (std::size_t g = 0; g < centres.size(); ++g) {
    const Vec3& c = centres[g];
    const Real r = radii[g];
    int lo[3] = {0, 0, 0}, hi[3] = {0, 0, 0};
    for (int a = 0; a < dim; ++a) {
      lo[a] = static_cast<int>(std::ceil((c[a] - r - box.lo[a]) / h[a] - 0.5));
      hi[a] = static_cast<int>(std::floor((c[a] + r - box.lo[a]) / h[a] - 0.5));
      if (!box.periodic[a]) {
        lo[a] = std::max(lo[a], 0);
        hi[a] = std::min(hi[a], n[a] - 1);
      } else if (hi[a] - lo[a] >= n[a]) {  // a grain wider than the box: every cell once
        lo[a] = 0;
        hi[a] = n[a] - 1;
      }
    }
    for (int k = lo[2]; k <= hi[2]; ++k) {
      const Real z = dim == 3 ? box.lo[2] + (k + 0.5) * h[2] - c[2] : 0.0;
      const int kk = dim == 3 ? ((k % n[2]) + n[2]) % n[2] : 0;
      for (int j = lo[1]; j <= hi[1]; ++j) {
        const Real y = box.lo[1] + (j + 0.5) * h[1] - c[1];
        const int jj = ((j % n[1]) + n[1]) % n[1];
        const Real rest = r * r - z * z - y * y;
        if (rest <= 0.0) continue;
        for (int i = lo[0]; i <= hi[0]; ++i) {
          const Real x = box.lo[0] + (i + 0.5) * h[0] - c[0];
          if (x * x >= rest) continue;
          const int ii = ((i % n[0]) + n[0]) % n[0];
          solid[(static_cast<std::size_t>(kk) * n[1] + jj) * n[0] + ii] = 1;
        }
      }
    }
  }
  return solid;
}

VoidStats analyze_void_mask(const std::vector<std::uint8_t>& solid, const std::array<int, 3>& n, const Vec3& h,
                            const Vec3& origin, const std::array<bool, 3>& periodic, int dim, int connectivity,
                            Real a_min, bool keep_labels) {
  if (connectivity == 0) connectivity = dim == 2 ? 4 : 6;
  if ((dim == 2 && connectivity != 4 && connectivity != 8) || (dim == 3 && connectivity != 6 && connectivity != 26))
    throw InputError(Diagnostic{"", 0, 0, "voids.connectivity", std::to_string(connectivity),
                                dim == 2 ? "2D voids connect through 4 (edges) or 8 (edges and corners) neighbours"
                                         : "3D voids connect through 6 (faces) or 26 neighbours"});
  const std::size_t cells = static_cast<std::size_t>(n[0]) * n[1] * n[2];
  if (solid.size() != cells) throw InputError(Diagnostic{"", 0, 0, "voids", "", "the mask does not match the grid"});
  VoidStats out;
  out.n = n;
  out.cell = h;
  out.connectivity = connectivity;
  const auto offsets = neighbour_offsets(dim, connectivity);
  const Real cell_size = dim == 3 ? h[0] * h[1] * h[2] : h[0] * h[1];
  constexpr std::int32_t kNone = -1;
  std::vector<std::int32_t> label(cells, kNone);
  std::vector<std::array<std::int16_t, 3>> wrap(cells);  // unwrapped = index + wrap * n, per axis
  std::vector<std::size_t> queue;
  std::size_t void_cells = 0;
  std::int32_t next = 0;
  std::vector<std::int32_t> counted_as;  // per component: its index in out.voids, or kScreenedCell
  for (std::size_t seed = 0; seed < cells; ++seed) {
    if (solid[seed] || label[seed] != kNone) continue;
    const std::int32_t id = next++;
    label[seed] = id;
    wrap[seed] = {0, 0, 0};
    queue.assign(1, seed);
    // Sums over the component's cell centres (unwrapped, relative to the seed's cell).
    const int si = static_cast<int>(seed % n[0]), sj = static_cast<int>((seed / n[0]) % n[1]),
              sk = static_cast<int>(seed / (static_cast<std::size_t>(n[0]) * n[1]));
    Vec3 s1 = Vec3::Zero();
    Mat3 s2 = Mat3::Zero();
    bool percolating = false;
    for (std::size_t q = 0; q < queue.size(); ++q) {
      const std::size_t c = queue[q];
      const int ci = static_cast<int>(c % n[0]), cj = static_cast<int>((c / n[0]) % n[1]),
                ck = static_cast<int>(c / (static_cast<std::size_t>(n[0]) * n[1]));
      const int u[3] = {ci + wrap[c][0] * n[0], cj + wrap[c][1] * n[1], ck + wrap[c][2] * n[2]};
      const Vec3 x((u[0] - si) * h[0], (u[1] - sj) * h[1], dim == 3 ? (u[2] - sk) * h[2] : 0.0);
      s1 += x;
      s2 += x * x.transpose();
      for (const auto& o : offsets) {
        int v[3] = {u[0] + o[0], u[1] + o[1], u[2] + o[2]};
        int idx[3], w[3];
        bool inside = true;
        for (int a = 0; a < 3; ++a) {
          const int m = n[a];
          const int f = static_cast<int>(std::floor(static_cast<double>(v[a]) / m));
          idx[a] = v[a] - f * m;
          w[a] = f;
          if (f != 0 && !periodic[a]) inside = false;
        }
        if (!inside) continue;
        const std::size_t nb = (static_cast<std::size_t>(idx[2]) * n[1] + idx[1]) * n[0] + idx[0];
        if (solid[nb]) continue;
        if (label[nb] == kNone) {
          label[nb] = id;
          wrap[nb] = {static_cast<std::int16_t>(w[0]), static_cast<std::int16_t>(w[1]), static_cast<std::int16_t>(w[2])};
          queue.push_back(nb);
        } else if (wrap[nb][0] != w[0] || wrap[nb][1] != w[1] || wrap[nb][2] != w[2]) {
          percolating = true;  // reached again through another image: the void wraps the box
        }
      }
    }
    const std::size_t m = queue.size();
    void_cells += m;
    const Real size = m * cell_size;
    if (size < a_min) {
      ++out.screened;
      counted_as.push_back(VoidStats::kScreenedCell);
      continue;
    }
    counted_as.push_back(static_cast<std::int32_t>(out.voids.size()));
    VoidShape v;
    v.cells = m;
    v.size = size;
    v.equivalent_radius = dim == 3 ? std::cbrt(3.0 * size / (4.0 * kPi)) : std::sqrt(size / kPi);
    v.percolating = percolating;
    const Vec3 mean = s1 / static_cast<Real>(m);
    Mat3 cov = s2 / static_cast<Real>(m) - mean * mean.transpose();
    // Each cell is a small square (cube), not a point: its own second moment h^2 / 12 per axis.
    for (int a = 0; a < dim; ++a) cov(a, a) += h[a] * h[a] / 12.0;
    Vec3 centre = origin + Vec3((si + 0.5) * h[0], (sj + 0.5) * h[1], dim == 3 ? (sk + 0.5) * h[2] : 0.0) + mean;
    for (int a = 0; a < dim; ++a) {
      if (!periodic[a]) continue;
      const Real Lw = n[a] * h[a];
      centre[a] -= Lw * std::floor((centre[a] - origin[a]) / Lw);
    }
    v.centroid = centre;
    if (dim == 2) {
      Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> es(cov.topLeftCorner<2, 2>());
      const Real lmin = std::max(es.eigenvalues()[0], 0.0), lmax = std::max(es.eigenvalues()[1], 0.0);
      v.aspect_ratio = lmin > 0 ? std::sqrt(lmax / lmin) : std::numeric_limits<Real>::infinity();
      const Eigen::Vector2d e = es.eigenvectors().col(1);
      v.orientation_deg = std::acos(std::min(1.0, std::abs(e.y()))) * 180.0 / kPi;
    } else {
      Eigen::SelfAdjointEigenSolver<Mat3> es(cov);
      const Real lmin = std::max(es.eigenvalues()[0], 0.0), lmax = std::max(es.eigenvalues()[2], 0.0);
      v.aspect_ratio = lmin > 0 ? std::sqrt(lmax / lmin) : std::numeric_limits<Real>::infinity();
      const Vec3 e = es.eigenvectors().col(2);
      v.orientation_deg = std::acos(std::min(1.0, std::abs(e.z()))) * 180.0 / kPi;
    }
    out.voids.push_back(v);
    out.total += size;
  }
  out.mean = out.voids.empty() ? 0.0 : out.total / static_cast<Real>(out.voids.size());
  if (keep_labels) {
    for (std::int32_t& l : label) l = l == kNone ? VoidStats::kSolidCell : counted_as[l];
    out.labels = std::move(label);
  }
  out.void_fraction = cells ? static_cast<Real>(void_cells) / static_cast<Real>(cells) : 0.0;
  return out;
}

VoidStats analyze_voids(const std::vector<Vec3>& centres, const std::vector<Real>& radii, const Box& box, int dim,
                        const VoidOptions& opt) {
  if (centres.size() != radii.size() || centres.empty())
    throw InputError(Diagnostic{"", 0, 0, "voids", "", "needs at least one grain, each with a radius"});
  Real h = opt.cell;
  if (!(h > 0)) h = 0.1 * *std::min_element(radii.begin(), radii.end());
  if (!(h > 0)) throw InputError(Diagnostic{"", 0, 0, "voids.cell", std::to_string(h), "the grid spacing must be positive"});
  const Vec3 L = box.length();
  std::array<int, 3> n{1, 1, 1};
  double total = 1.0;
  for (int a = 0; a < dim; ++a) {
    n[a] = std::max(1, static_cast<int>(std::lround(L[a] / h)));
    total *= n[a];
  }
  if (total > 2.0e9)
    throw InputError(Diagnostic{"", 0, 0, "voids.cell", std::to_string(h),
                                "the grid would have more than 2e9 cells; choose a coarser spacing"});
  Vec3 hv = Vec3::Ones();
  for (int a = 0; a < dim; ++a) hv[a] = L[a] / n[a];
  const auto solid = rasterise_grains(centres, radii, box, dim, n);
  return analyze_void_mask(solid, n, hv, box.lo, box.periodic, dim, opt.connectivity, opt.a_min, opt.keep_labels);
}

std::vector<std::uint8_t> rasterise_polygons(const std::vector<std::vector<Vec3>>& polygons, const Box& box,
                                             const std::array<int, 3>& n) {
  const Vec3 L = box.length();
  const Real hx = L[0] / n[0], hy = L[1] / n[1];
  std::vector<std::uint8_t> solid(static_cast<std::size_t>(n[0]) * n[1], 0);
  for (const auto& poly : polygons) {
    if (poly.size() < 3) continue;
    Real x0 = 1e300, x1 = -1e300, y0 = 1e300, y1 = -1e300;
    for (const Vec3& p : poly) x0 = std::min(x0, p.x()), x1 = std::max(x1, p.x()), y0 = std::min(y0, p.y()), y1 = std::max(y1, p.y());
    const int i0 = static_cast<int>(std::ceil((x0 - box.lo[0]) / hx - 0.5)), i1 = static_cast<int>(std::floor((x1 - box.lo[0]) / hx - 0.5));
    const int j0 = static_cast<int>(std::ceil((y0 - box.lo[1]) / hy - 0.5)), j1 = static_cast<int>(std::floor((y1 - box.lo[1]) / hy - 0.5));
    for (int j = j0; j <= j1; ++j) {
      if (!box.periodic[1] && (j < 0 || j >= n[1])) continue;
      const Real y = box.lo[1] + (j + 0.5) * hy;
      // Crossings of the row with the polygon's edges, sorted: inside between pairs.
      std::vector<Real> xs;
      for (std::size_t k = 0; k < poly.size(); ++k) {
        const Vec3 &a = poly[k], &b = poly[(k + 1) % poly.size()];
        if ((a.y() > y) == (b.y() > y)) continue;
        xs.push_back(a.x() + (y - a.y()) / (b.y() - a.y()) * (b.x() - a.x()));
      }
      std::sort(xs.begin(), xs.end());
      const int jj = ((j % n[1]) + n[1]) % n[1];
      for (std::size_t q = 0; q + 1 < xs.size(); q += 2)
        for (int i = std::max(i0, static_cast<int>(std::ceil((xs[q] - box.lo[0]) / hx - 0.5)));
             i <= std::min(i1, static_cast<int>(std::floor((xs[q + 1] - box.lo[0]) / hx - 0.5))); ++i) {
          if (!box.periodic[0] && (i < 0 || i >= n[0])) continue;
          const int ii = ((i % n[0]) + n[0]) % n[0];
          solid[static_cast<std::size_t>(jj) * n[0] + ii] = 1;
        }
    }
  }
  return solid;
}

VoidStats analyze_polygon_voids(const std::vector<std::vector<Vec3>>& polygons, const Box& box, const VoidOptions& opt) {
  if (!(opt.cell > 0)) throw InputError(Diagnostic{"", 0, 0, "voids.cell", std::to_string(opt.cell), "the grid spacing must be positive"});
  const Vec3 L = box.length();
  std::array<int, 3> n{1, 1, 1};
  for (int a = 0; a < 2; ++a) n[a] = std::max(1, static_cast<int>(std::lround(L[a] / opt.cell)));
  if (static_cast<double>(n[0]) * n[1] > 2.0e9)
    throw InputError(Diagnostic{"", 0, 0, "voids.cell", std::to_string(opt.cell), "the grid would have more than 2e9 cells; choose a coarser spacing"});
  const Vec3 hv(L[0] / n[0], L[1] / n[1], 1.0);
  return analyze_void_mask(rasterise_polygons(polygons, box, n), n, hv, box.lo, box.periodic, 2, opt.connectivity, opt.a_min,
                           opt.keep_labels);
}

std::vector<Real> density_histogram(const std::vector<Real>& values, Real lo, Real hi, int bins) {
  std::vector<Real> pdf(static_cast<std::size_t>(std::max(bins, 1)), 0.0);
  if (!(hi > lo) || values.empty()) return pdf;
  const Real w = (hi - lo) / pdf.size();
  std::size_t counted = 0;
  for (Real v : values) {
    if (!(v >= lo && v <= hi)) continue;
    const std::size_t b = std::min(pdf.size() - 1, static_cast<std::size_t>((v - lo) / w));
    pdf[b] += 1.0;
    ++counted;
  }
  if (counted)
    for (Real& p : pdf) p /= counted * w;
  return pdf;
}

}  // namespace grainlab
