#include "physics/grain_assembly.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace grainlab {

void GrainAssembly::add(const DeformableGrain& g) {
  if (grains.empty()) {
    material = g.material;
    density = g.density;
  }
  Grain gr;
  gr.node0 = static_cast<std::uint32_t>(x.size());
  gr.nodes = static_cast<std::uint32_t>(g.nodes());
  for (std::size_t i = 0; i < g.nodes(); ++i) {
    X.push_back(g.X[i]);
    x.push_back(g.x[i]);
    v.push_back(Vec3::Zero());
    f.push_back(Vec3::Zero());
    load.push_back(Vec3::Zero());
    mass.push_back(g.mass[i]);
    grain_of.push_back(static_cast<std::uint32_t>(grains.size()));
  }
  for (std::size_t e = 0; e < g.tri.size(); ++e) {
    tri.push_back({g.tri[e][0] + gr.node0, g.tri[e][1] + gr.node0, g.tri[e][2] + gr.node0});
    ref.push_back(g.ref[e]);
  }
  for (std::uint32_t b : g.boundary) gr.boundary.push_back(b + gr.node0);
  grains.push_back(std::move(gr));
}

Real GrainAssembly::compute_forces() {
  const std::size_t n = x.size();
  for (std::size_t i = 0; i < n; ++i) f[i] = load[i];
  Real energy = add_triangle_forces(material, tri, ref, x, f);
  // Boundary segments binned by their midpoints (wrapped into the cell) on a grid of cells at
  // least a segment plus the capture depth wide: a node meets every segment it can overlap in
  // its own and the 8 neighbouring cells.
  struct Segment {
    std::uint32_t a, b, grain, prev, next;  // prev / next: the neighbouring segments of the loop
  };
  std::vector<Segment> segs;
  Real longest = 0;
  for (std::uint32_t g = 0; g < grains.size(); ++g) {
    const auto& B = grains[g].boundary;
    const auto base = static_cast<std::uint32_t>(segs.size()), m = static_cast<std::uint32_t>(B.size());
    for (std::uint32_t k = 0; k < m; ++k) {
      segs.push_back({B[k], B[(k + 1) % m], g, base + (k + m - 1) % m, base + (k + 1) % m});
      longest = std::max(longest, (x[B[(k + 1) % B.size()]] - x[B[k]]).norm());
    }
  }
  const Real cs = longest + capture;
  const int nx = std::max(1, static_cast<int>(std::floor(Lx / cs))), ny = std::max(1, static_cast<int>(std::floor(Ly / cs)));
  auto wrap = [](Real u, Real L) { return u - L * std::floor(u / L); };
  auto cell_of = [&](const Vec3& p, int& cx, int& cy) {
    cx = std::min(nx - 1, static_cast<int>(wrap(p.x(), Lx) / Lx * nx));
    cy = std::min(ny - 1, static_cast<int>(wrap(p.y(), Ly) / Ly * ny));
  };
  std::vector<std::vector<std::uint32_t>> bins(static_cast<std::size_t>(nx) * ny);
  for (std::uint32_t s = 0; s < segs.size(); ++s) {
    int cx, cy;
    cell_of(0.5 * (x[segs[s].a] + x[segs[s].b]), cx, cy);
    bins[static_cast<std::size_t>(cy) * nx + cx].push_back(s);
  }
  auto min_image = [&](Vec3 d) {
    d.x() -= Lx * std::round(d.x() / Lx);
    d.y() -= Ly * std::round(d.y() / Ly);
    return d;
  };
  contacts = 0;
  sliding = 0;
  max_overlap = 0;
  std::unordered_map<std::uint64_t, Anchor> next_anchors;
  const Real kt = friction_k > 0 ? friction_k : contact_k;
  std::vector<int> cells;
  // Per node, the grains it overlaps: the nearest overlapped segment of each (a few entries, not
  // one per grain of the assembly).
  struct Candidate {
    std::uint32_t grain, seg;
    Real d;
  };
  std::vector<Candidate> best;
  for (std::uint32_t g = 0; g < grains.size(); ++g)
    for (std::uint32_t p : grains[g].boundary) {
      int cx, cy;
      cell_of(x[p], cx, cy);
      cells.clear();
      for (int dy = -1; dy <= 1; ++dy)
        for (int dx = -1; dx <= 1; ++dx) {
          const int c = ((cy + dy + ny) % ny) * nx + (cx + dx + nx) % nx;
          if (std::find(cells.begin(), cells.end(), c) == cells.end()) cells.push_back(c);
        }
      // Per other grain (or its own periodic image), the segment the node overlaps least deeply.
      best.clear();
      for (int c : cells)
        for (std::uint32_t s : bins[static_cast<std::size_t>(c)]) {
          const Segment& sg = segs[s];
          const Vec3 e = x[sg.b] - x[sg.a];
          const Real len2 = e.squaredNorm();
          if (!(len2 > 0)) continue;
          const Vec3 ap = min_image(x[p] - x[sg.a]);
          // A grain meets its own periodic images (a cell narrower than two grains), never itself.
          if (sg.grain == g && (ap - (x[p] - x[sg.a])).squaredNorm() < 1e-24 * (Lx * Lx + Ly * Ly)) continue;
          const Real t = ap.dot(e) / len2;
          if (t < 0 || t > 1) continue;
          const Real d = (ap.x() * e.y() - ap.y() * e.x()) / std::sqrt(len2);  // outward normal (e.y, -e.x)
          if (d >= 0 || d < -capture) continue;
          auto it = std::find_if(best.begin(), best.end(), [&](const Candidate& c) { return c.grain == sg.grain; });
          if (it == best.end()) best.push_back({sg.grain, s, d});
          else if (d > it->d) *it = {sg.grain, s, d};
        }
      std::sort(best.begin(), best.end(), [](const Candidate& a, const Candidate& b) { return a.grain < b.grain; });
      for (const Candidate& cand : best) {
        const std::uint32_t h = cand.grain;
        const Segment& sg = segs[cand.seg];
        const Vec3 e = x[sg.b] - x[sg.a];
        const Real len = e.norm();
        Vec3 nrm(e.y() / len, -e.x() / len, 0.0);
        const Vec3 ap = min_image(x[p] - x[sg.a]);
        Real t = ap.dot(e) / (len * len), d = cand.d;
        // At a corner (the node also overlaps the neighbouring segment that shares the nearer
        // end) the push is along the bisector of the two normals, from the corner node, which
        // takes the whole reaction: a vertex meeting a vertex is pushed straight apart.
        std::uint32_t corner = 0xffffffffu;
        {
          const Segment& nb = segs[t < 0.5 ? sg.prev : sg.next];
          const std::uint32_t v = t < 0.5 ? sg.a : sg.b;
          const Vec3 e2 = x[nb.b] - x[nb.a];
          const Real len2 = e2.squaredNorm();
          const Vec3 ap2 = min_image(x[p] - x[nb.a]);
          const Real t2 = len2 > 0 ? ap2.dot(e2) / len2 : -1.0;
          const Real d2 = len2 > 0 ? (ap2.x() * e2.y() - ap2.y() * e2.x()) / std::sqrt(len2) : 0.0;
          if (t2 >= 0 && t2 <= 1 && d2 < 0 && d2 > -capture) {
            Vec3 nc = nrm + Vec3(e2.y(), -e2.x(), 0.0) / std::sqrt(len2);
            nc.normalize();
            const Real dc = min_image(x[p] - x[v]).dot(nc);
            if (dc < 0) {
              nrm = nc;
              d = dc;
              corner = v;
              t = v == sg.a ? 0.0 : 1.0;
            }
          }
        }
        Vec3 fp = contact_k * (-d) * nrm;
        if (mu > 0) {
          // The tangential spring from the anchor's material point, capped at mu |f_n|.
          const std::uint64_t key = (static_cast<std::uint64_t>(p) << 32) | h;
          const auto it = anchors.find(key);
          Anchor an = it != anchors.end() ? it->second : Anchor{sg.a, sg.b, t};
          const Vec3 tau(-nrm.y(), nrm.x(), 0.0);
          const Vec3 at = x[an.a] + an.t * (x[an.b] - x[an.a]);
          const Real gt = min_image(x[p] - at).dot(tau);
          Real ft = -kt * gt;
          const Real cap = mu * contact_k * (-d);
          if (std::abs(ft) > cap) {
            ft = ft > 0 ? cap : -cap;
            ++sliding;
            // Slip: the anchor moves to where the spring carries exactly the cap.
            // p projects at t on the current segment; the anchor sits cap / kt behind it along tau.
            an = Anchor{sg.a, sg.b, std::clamp(t - std::copysign(cap / kt, gt) / len, 0.0, 1.0)};
          }
          next_anchors[key] = an;
          fp += ft * tau;
        }
        f[p] += fp;
        if (corner != 0xffffffffu) {
          f[corner] -= fp;
        } else {
          f[sg.a] -= (1.0 - t) * fp;
          f[sg.b] -= t * fp;
        }
        energy += 0.5 * contact_k * d * d;
        ++contacts;
        max_overlap = std::max(max_overlap, -d);
      }
    }
  if (mu > 0) anchors = std::move(next_anchors);
  return energy;
}

Real GrainAssembly::min_J() const { return min_triangle_J(tri, ref, x); }

FireResult GrainAssembly::relax(Real tol, int max_iterations) {
  Real hmin = std::numeric_limits<Real>::infinity();
  for (const TriangleRef& r : ref) hmin = std::min(hmin, std::sqrt(2.0 * r.area));
  const Real dt_max = 0.5 * hmin / std::sqrt((material.lambda + 2.0 * material.mu + contact_k) / density);
  return fire_relax(x, v, f, mass, dt_max, tol, max_iterations, [&] { compute_forces(); }, [&] { return min_J() > 0.0; });
}

void GrainAssembly::compress_to(Real new_Ly) {
  const Real s = new_Ly / Ly;
  for (Vec3& p : x) p.y() *= s;
  Ly = new_Ly;
}

Real GrainAssembly::packing_fraction() const {
  Real a = 0.0;
  for (const Grain& g : grains) a += polygon_area(x, g.boundary);
  return a / (Lx * Ly);
}

std::array<Real, 3> GrainAssembly::mean_stress() const {
  std::array<Real, 3> s{0, 0, 0};
  for (std::size_t e = 0; e < tri.size(); ++e) {
    const auto& t = tri[e];
    const TriangleResult r = neo_hookean_triangle(material, ref[e], x[t[0]], x[t[1]], x[t[2]]);
    for (int k = 0; k < 3; ++k) s[k] += ref[e].area * r.J * r.stress[k];
  }
  for (Real& v : s) v /= Lx * Ly;
  return s;
}

std::vector<Real> GrainAssembly::grain_stress_yy() const {
  std::vector<Real> sum(grains.size(), 0.0), area(grains.size(), 0.0);
  for (std::size_t e = 0; e < tri.size(); ++e) {
    const auto& t = tri[e];
    const TriangleResult r = neo_hookean_triangle(material, ref[e], x[t[0]], x[t[1]], x[t[2]]);
    const std::uint32_t g = grain_of[t[0]];
    sum[g] += ref[e].area * r.J * r.stress[1];
    area[g] += ref[e].area * r.J;
  }
  for (std::size_t g = 0; g < sum.size(); ++g) sum[g] /= area[g];
  return sum;
}

std::vector<std::vector<Vec3>> GrainAssembly::polygons() const {
  std::vector<std::vector<Vec3>> out;
  for (const Grain& g : grains) {
    const Vec3& p0 = x[g.boundary[0]];
    const Vec3 shift(Lx * std::floor(p0.x() / Lx), Ly * std::floor(p0.y() / Ly), 0.0);
    std::vector<Vec3> poly;
    for (std::uint32_t b : g.boundary) poly.push_back(x[b] - shift);
    out.push_back(std::move(poly));
  }
  return out;
}

}  // namespace grainlab
