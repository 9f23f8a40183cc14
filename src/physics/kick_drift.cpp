#include "physics/kick_drift.hpp"

#include <cmath>

#include "core/avx512.hpp"
#include "core/cpu.hpp"
#include "core/small_angle.hpp"
#include "model/particles.hpp"

namespace grainlab {

#ifdef GRAINLAB_HAVE_AVX512

namespace {

GRAINLAB_AVX512_WARNINGS_OFF

using V = __m512d;

using avx512::add;
using avx512::bc;
using avx512::load_rows3;
using avx512::mul;
using avx512::sq3;
using avx512::store_rows3;
using avx512::sub;

// x, y, z and w of the 8 consecutive quaternions at p (Eigen's coefficient order x, y, z, w) in
// lanes.
GRAINLAB_AVX512_TARGET inline void load_quats(const double* p, V& x, V& y, V& z, V& w) {
  const V q01 = _mm512_loadu_pd(p), q23 = _mm512_loadu_pd(p + 8);
  const V q45 = _mm512_loadu_pd(p + 16), q67 = _mm512_loadu_pd(p + 24);
  const V t0 = _mm512_unpacklo_pd(q01, q23);  // x0 x2 z0 z2 x1 x3 z1 z3
  const V t1 = _mm512_unpackhi_pd(q01, q23);  // y0 y2 w0 w2 y1 y3 w1 w3
  const V t2 = _mm512_unpacklo_pd(q45, q67);
  const V t3 = _mm512_unpackhi_pd(q45, q67);
  const __m512i first = _mm512_setr_epi64(0, 4, 1, 5, 8, 12, 9, 13), second = _mm512_setr_epi64(2, 6, 3, 7, 10, 14, 11, 15);
  x = _mm512_permutex2var_pd(t0, first, t2);
  z = _mm512_permutex2var_pd(t0, second, t2);
  y = _mm512_permutex2var_pd(t1, first, t3);
  w = _mm512_permutex2var_pd(t1, second, t3);
}

// Stores lanes k of x, y, z, w as the 8 consecutive quaternions at p, only the lanes in `mask`.
GRAINLAB_AVX512_TARGET inline void store_quats(double* p, __mmask8 mask, V x, V y, V z, V w) {
  const __m512i lo = _mm512_setr_epi64(0, 2, 8, 10, 1, 3, 9, 11), hi = _mm512_setr_epi64(4, 6, 12, 14, 5, 7, 13, 15);
  const V t0 = _mm512_permutex2var_pd(x, lo, z), t2 = _mm512_permutex2var_pd(x, hi, z);
  const V t1 = _mm512_permutex2var_pd(y, lo, w), t3 = _mm512_permutex2var_pd(y, hi, w);
  const V q[4] = {_mm512_unpacklo_pd(t0, t1), _mm512_unpackhi_pd(t0, t1), _mm512_unpacklo_pd(t2, t3),
                  _mm512_unpackhi_pd(t2, t3)};
  for (unsigned g = 0; g < 4; ++g) {
    const unsigned m = (((mask >> (2 * g)) & 1u) ? 0x0Fu : 0u) | (((mask >> (2 * g + 1)) & 1u) ? 0xF0u : 0u);
    if (m) _mm512_mask_storeu_pd(p + 8 * g, static_cast<__mmask8>(m), q[g]);
  }
}

GRAINLAB_AVX512_TARGET inline __mmask8 not_finite(V a) { return _mm512_fpclass_pd_mask(a, 0x99); }  // NaN or inf

// The lanes whose fix flags (one per 64-bit lane) lack `bit`.
GRAINLAB_AVX512_TARGET inline __mmask8 lacking(__m512i fix, unsigned bit) {
  return static_cast<__mmask8>(~_mm512_test_epi64_mask(fix, _mm512_set1_epi64(bit)));
}

// f[i0 .. i0 + 7] (+ d[i0 .. i0 + 7] where d is given) in lanes: KickPass::kick's F + F_d.
GRAINLAB_AVX512_TARGET inline void load_with_damping(const Vec3* f, const Vec3* d, std::size_t i0, V& x, V& y, V& z) {
  load_rows3(f[i0].data(), 0xFF, x, y, z);
  if (!d) return;
  V dx, dy, dz;
  load_rows3(d[i0].data(), 0xFF, dx, dy, dz);
  x = add(x, dx);
  y = add(y, dy);
  z = add(z, dz);
}

GRAINLAB_AVX512_TARGET void group(const KickDriftArgs& a, std::size_t i0, DriftChecks& c) {
  const V zero = _mm512_setzero_pd(), one = bc(1.0);
  const __m512i fix = _mm512_cvtepu8_epi64(_mm_loadl_epi64(reinterpret_cast<const __m128i*>(a.fix + i0)));

  // KickPass::kick: v + (h / m) (F + F_d) in the free components.
  V fx, fy, fz, vx, vy, vz;
  load_with_damping(a.f, a.damp ? a.fd : nullptr, i0, fx, fy, fz);
  const V hm = mul(bc(a.h), _mm512_loadu_pd(a.inv_mass + i0));
  load_rows3(a.v[i0].data(), 0xFF, vx, vy, vz);
  vx = _mm512_mask_add_pd(vx, lacking(fix, kFixVelocityX), vx, mul(hm, fx));
  vy = _mm512_mask_add_pd(vy, lacking(fix, kFixVelocityY), vy, mul(hm, fy));
  vz = _mm512_mask_add_pd(vz, lacking(fix, kFixVelocityZ), vz, mul(hm, fz));
  store_rows3(a.v[i0].data(), 0xFF, vx, vy, vz);
  V wx = zero, wy = zero, wz = zero;
  if (a.spin) {
    V tx, ty, tz;
    load_with_damping(a.t, a.damp ? a.td : nullptr, i0, tx, ty, tz);
    const V hi = mul(bc(a.h), _mm512_loadu_pd(a.inv_inertia + i0));
    const __mmask8 turning = lacking(fix, kFixSpin);
    load_rows3(a.w[i0].data(), 0xFF, wx, wy, wz);
    wx = _mm512_mask_add_pd(wx, turning, wx, mul(hi, tx));
    wy = _mm512_mask_add_pd(wy, turning, wy, mul(hi, ty));
    wz = _mm512_mask_add_pd(wz, turning, wz, mul(hi, tz));
    store_rows3(a.w[i0].data(), turning, wx, wy, wz);
  }

  // The drift: x + dt v.
  const V dt = bc(a.dt);
  V xx, xy, xz;
  load_rows3(a.x[i0].data(), 0xFF, xx, xy, xz);
  xx = add(xx, mul(dt, vx));
  xy = add(xy, mul(dt, vy));
  xz = add(xz, mul(dt, vz));
  store_rows3(a.x[i0].data(), 0xFF, xx, xy, xz);

  // The orientation: turned() of small_angle.hpp where w2 > 0.
  V w2 = zero;
  if (a.spin) {
    w2 = sq3(wx, wy, wz);
    const __mmask8 turn = _mm512_cmp_pd_mask(w2, zero, _CMP_GT_OQ);
    if (turn) {
      double* const q = a.q[i0].coeffs().data();
      const V h2 = mul(bc(0.25 * (a.dt * a.dt)), w2);
      const __mmask8 small = _mm512_mask_cmp_pd_mask(turn, h2, bc(1e-6), _CMP_LT_OQ);
      const V cw = sub(one, mul(h2, sub(bc(0.5), mul(h2, bc(1.0 / 24.0)))));                          // cos_small
      const V k = mul(bc(0.5 * a.dt), sub(one, mul(h2, sub(bc(1.0 / 6.0), mul(h2, bc(1.0 / 120.0))))));  // sinc_small
      const V ax = mul(k, wx), ay = mul(k, wy), az = mul(k, wz);
      V bx, by, bz, bw;
      load_quats(q, bx, by, bz, bw);
      // (c, k w) * q as Eigen's SSE2 quaternion product for doubles forms it.
      const V rx = sub(add(mul(cw, bx), mul(ay, bz)), sub(mul(az, by), mul(ax, bw)));
      const V ry = add(add(mul(cw, by), mul(ay, bw)), sub(mul(az, bx), mul(ax, bz)));
      const V rz = add(sub(mul(cw, bz), mul(ay, bx)), add(mul(az, bw), mul(ax, by)));
      const V rw = sub(sub(mul(cw, bw), mul(ay, by)), add(mul(az, bz), mul(ax, bx)));
      // Quat::squaredNorm as Eigen's two-wide sum: (x^2 + z^2) + (y^2 + w^2).
      const V n2 = add(add(mul(rx, rx), mul(rz, rz)), add(mul(ry, ry), mul(rw, rw)));
      const V dev = _mm512_castsi512_pd(
          _mm512_andnot_si512(_mm512_set1_epi64(INT64_MIN), _mm512_castpd_si512(sub(n2, one))));  // |n2 - 1|
      const __mmask8 unit = _mm512_mask_cmp_pd_mask(small, dev, bc(1e-6), _CMP_LT_OQ);
      const V s = sub(bc(1.5), mul(bc(0.5), n2));
      store_quats(q, unit, mul(rx, s), mul(ry, s), mul(rz, s), mul(rw, s));
      // A large turn, or an orientation far from unit length: the scalar function.
      const unsigned slow = turn & ~unit & 0xFFu;
      if (slow) {
        alignas(64) double l[4][8];
        _mm512_store_pd(l[0], wx);
        _mm512_store_pd(l[1], wy);
        _mm512_store_pd(l[2], wz);
        _mm512_store_pd(l[3], w2);
        for (unsigned j = 0; j < 8; ++j)
          if (slow & (1u << j)) a.q[i0 + j] = turned(a.q[i0 + j], Vec3(l[0][j], l[1][j], l[2][j]), l[3][j], a.dt);
      }
    }
  }

  // The checks: (x - x_build)^2, (|v| dt)^2 against (r / 2)^2, and finite values.
  V bx, by, bz;
  load_rows3(a.x_build[i0].data(), 0xFF, bx, by, bz);
  const V d2 = sq3(sub(xx, bx), sub(xy, by), sub(xz, bz));
  const V mv2 = mul(sq3(vx, vy, vz), bc(a.dt * a.dt));
  const V r = _mm512_loadu_pd(a.radius + i0);
  const __mmask8 bad = static_cast<__mmask8>(not_finite(d2) | not_finite(mv2) | not_finite(w2));
  const __mmask8 fast = _mm512_cmp_pd_mask(mv2, mul(mul(bc(0.25), r), r), _CMP_GT_OQ);
  c.bad |= bad != 0;
  c.fast |= fast != 0;
  const __mmask8 number = static_cast<__mmask8>(~_mm512_cmp_pd_mask(d2, d2, _CMP_UNORD_Q));
  if (number) c.disp2 = std::max(c.disp2, _mm512_mask_reduce_max_pd(number, d2));
}

GRAINLAB_AVX512_WARNINGS_ON

}  // namespace

bool kick_drift_vector() { return cpu_has_avx512(); }

void kick_drift8(const KickDriftArgs& a, std::size_t i0, DriftChecks& c) { group(a, i0, c); }

#else

bool kick_drift_vector() { return false; }
void kick_drift8(const KickDriftArgs&, std::size_t, DriftChecks&) {}

#endif

}  // namespace grainlab
