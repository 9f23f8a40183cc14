#pragma once
// Helpers of the AVX-512 kernels: moving Vec3 (3 doubles, array of structures) in and out of
// lanes. Only for functions compiled with GRAINLAB_AVX512_TARGET and called where
// cpu_has_avx512() (core/cpu.hpp) holds.
#if defined(__x86_64__) && defined(__GNUC__)
#define GRAINLAB_HAVE_AVX512 1
#include <immintrin.h>

#include <array>
#include <cstddef>
#include <cstdint>

#define GRAINLAB_AVX512_TARGET __attribute__((target("avx512f,avx512vl,avx512bw,avx512dq")))

// GCC 12's AVX-512 headers start masked operations from an undefined vector, which
// -Wmaybe-uninitialized and -Wuninitialized report in every caller: code with intrinsics goes
// between these two.
#define GRAINLAB_AVX512_WARNINGS_OFF                                 \
  _Pragma("GCC diagnostic push")                                     \
  _Pragma("GCC diagnostic ignored \"-Wmaybe-uninitialized\"")       \
  _Pragma("GCC diagnostic ignored \"-Wuninitialized\"")
#define GRAINLAB_AVX512_WARNINGS_ON _Pragma("GCC diagnostic pop")

GRAINLAB_AVX512_WARNINGS_OFF

namespace grainlab::avx512 {

// Lane-wise arithmetic, each one IEEE operation (the build forms no fused multiply-adds), so a
// kernel written with them rounds as the scalar expression it spells out.
GRAINLAB_AVX512_TARGET inline __m512d bc(double x) { return _mm512_set1_pd(x); }
GRAINLAB_AVX512_TARGET inline __m512d add(__m512d a, __m512d b) { return _mm512_add_pd(a, b); }
GRAINLAB_AVX512_TARGET inline __m512d sub(__m512d a, __m512d b) { return _mm512_sub_pd(a, b); }
GRAINLAB_AVX512_TARGET inline __m512d mul(__m512d a, __m512d b) { return _mm512_mul_pd(a, b); }
GRAINLAB_AVX512_TARGET inline __m512d dvd(__m512d a, __m512d b) { return _mm512_div_pd(a, b); }
// (x a + y b) + z c, Eigen's order for the dot product of two Vec3.
GRAINLAB_AVX512_TARGET inline __m512d dot3(__m512d x, __m512d y, __m512d z, __m512d a, __m512d b, __m512d c) {
  return add(add(mul(x, a), mul(y, b)), mul(z, c));
}
GRAINLAB_AVX512_TARGET inline __m512d sq3(__m512d x, __m512d y, __m512d z) { return dot3(x, y, z, x, y, z); }
// -a, the sign bit flipped (as the scalar unary minus; 0 - a differs at a = +0).
GRAINLAB_AVX512_TARGET inline __m512d neg(__m512d a) {
  return _mm512_castsi512_pd(_mm512_xor_si512(_mm512_castpd_si512(a), _mm512_set1_epi64(INT64_MIN)));
}
// a x b in lanes, as Eigen's cross product of two Vec3.
GRAINLAB_AVX512_TARGET inline void cross(__m512d ax, __m512d ay, __m512d az, __m512d bx, __m512d by, __m512d bz, __m512d& cx,
                                         __m512d& cy, __m512d& cz) {
  cx = sub(mul(ay, bz), mul(az, by));
  cy = sub(mul(az, bx), mul(ax, bz));
  cz = sub(mul(ax, by), mul(ay, bx));
}

// x, y and z of the 8 Vec3 base[jj[k]] in lanes k: a 3-double load each, then a transpose. Six
// gathers (microcoded) were 17% slower for the whole step with the network in L2.
GRAINLAB_AVX512_TARGET inline void load_lanes(const double* base, const std::uint32_t* jj, __m512d& ox, __m512d& oy,
                                              __m512d& oz) {
  __m512d z[4];
  for (int k = 0; k < 4; ++k) {
    const __m256d lo = _mm256_maskz_loadu_pd(7, base + 3 * static_cast<std::size_t>(jj[k]));
    const __m256d hi = _mm256_maskz_loadu_pd(7, base + 3 * static_cast<std::size_t>(jj[k + 4]));
    z[k] = _mm512_insertf64x4(_mm512_castpd256_pd512(lo), hi, 1);  // x_k y_k z_k 0 x_k+4 y_k+4 z_k+4 0
  }
  const __m512d t0 = _mm512_unpacklo_pd(z[0], z[1]);  // x0 x1 z0 z1 x4 x5 z4 z5
  const __m512d t1 = _mm512_unpackhi_pd(z[0], z[1]);  // y0 y1 0 0 y4 y5 0 0
  const __m512d t2 = _mm512_unpacklo_pd(z[2], z[3]);  // x2 x3 z2 z3 x6 x7 z6 z7
  const __m512d t3 = _mm512_unpackhi_pd(z[2], z[3]);
  const __m512i first_pairs = _mm512_setr_epi64(0, 1, 8, 9, 4, 5, 12, 13);
  const __m512i second_pairs = _mm512_setr_epi64(2, 3, 10, 11, 6, 7, 14, 15);
  ox = _mm512_permutex2var_pd(t0, first_pairs, t2);
  oy = _mm512_permutex2var_pd(t1, first_pairs, t3);
  oz = _mm512_permutex2var_pd(t0, second_pairs, t2);
}

// The 8 doubles base[idx[k]] in lanes k, by scalar loads. A gather is microcoded on some CPUs, and
// its index vector, loaded from the 8 indices just stored one by one, waits until those stores
// leave the store buffer (no store forwarding into a wider load): 15% of the linear-contact step.
// The 8 doubles *at(k) in lanes k, by scalar loads (at: lane -> const double*).
template <class At>
GRAINLAB_AVX512_TARGET inline __m512d load_each(At at) {
  __m128d q[4];
  for (int k = 0; k < 4; ++k) q[k] = _mm_loadh_pd(_mm_load_sd(at(2 * k)), at(2 * k + 1));
  const __m256d lo = _mm256_insertf128_pd(_mm256_castpd128_pd256(q[0]), q[1], 1);
  const __m256d hi = _mm256_insertf128_pd(_mm256_castpd128_pd256(q[2]), q[3], 1);
  return _mm512_insertf64x4(_mm512_castpd256_pd512(lo), hi, 1);
}
GRAINLAB_AVX512_TARGET inline __m512d load_scalars(const double* base, const std::uint32_t* idx) {
  return load_each([&](int k) { return base + idx[k]; });
}

// The masks of 24 doubles (8 consecutive Vec3) for a mask of 8 lanes: lane k's bits at 3k .. 3k + 2.
constexpr std::array<std::uint32_t, 256> make_rows3_masks() {
  std::array<std::uint32_t, 256> m{};
  for (unsigned lanes = 0; lanes < 256; ++lanes)
    for (unsigned k = 0; k < 8; ++k)
      if (lanes & (1u << k)) m[lanes] |= 7u << (3 * k);
  return m;
}
inline constexpr std::array<std::uint32_t, 256> kRows3Masks = make_rows3_masks();

// x, y and z of the 8 consecutive Vec3 at p in lanes k, reading only the lanes in `live` (the
// others are zero).
GRAINLAB_AVX512_TARGET inline void load_rows3(const double* p, __mmask8 live, __m512d& x, __m512d& y, __m512d& z) {
  const std::uint32_t m = kRows3Masks[live];
  const __m512d a = _mm512_maskz_loadu_pd(static_cast<__mmask8>(m), p);        // x0 y0 z0 x1 y1 z1 x2 y2
  const __m512d b = _mm512_maskz_loadu_pd(static_cast<__mmask8>(m >> 8), p + 8);  // z2 x3 y3 z3 x4 y4 z4 x5
  const __m512d c = _mm512_maskz_loadu_pd(static_cast<__mmask8>(m >> 16), p + 16);  // y5 z5 x6 y6 z6 x7 y7 z7
  x = _mm512_permutex2var_pd(_mm512_permutex2var_pd(a, _mm512_setr_epi64(0, 3, 6, 9, 12, 15, 0, 0), b),
                             _mm512_setr_epi64(0, 1, 2, 3, 4, 5, 10, 13), c);
  y = _mm512_permutex2var_pd(_mm512_permutex2var_pd(a, _mm512_setr_epi64(1, 4, 7, 10, 13, 0, 0, 0), b),
                             _mm512_setr_epi64(0, 1, 2, 3, 4, 8, 11, 14), c);
  z = _mm512_permutex2var_pd(_mm512_permutex2var_pd(a, _mm512_setr_epi64(2, 5, 8, 11, 14, 0, 0, 0), b),
                             _mm512_setr_epi64(0, 1, 2, 3, 4, 9, 12, 15), c);
}

// Stores lanes k of x, y and z as the 8 consecutive Vec3 at p, writing only the lanes in `mask`.
GRAINLAB_AVX512_TARGET inline void store_rows3(double* p, __mmask8 mask, __m512d x, __m512d y, __m512d z) {
  const std::uint32_t m = kRows3Masks[mask];
  const __m512d a = _mm512_permutex2var_pd(_mm512_permutex2var_pd(x, _mm512_setr_epi64(0, 8, 0, 1, 9, 0, 2, 10), y),
                                           _mm512_setr_epi64(0, 1, 8, 3, 4, 9, 6, 7), z);
  const __m512d b = _mm512_permutex2var_pd(_mm512_permutex2var_pd(x, _mm512_setr_epi64(0, 3, 11, 0, 4, 12, 0, 5), y),
                                           _mm512_setr_epi64(10, 1, 2, 11, 4, 5, 12, 7), z);
  const __m512d c = _mm512_permutex2var_pd(_mm512_permutex2var_pd(x, _mm512_setr_epi64(13, 0, 6, 14, 0, 7, 15, 0), y),
                                           _mm512_setr_epi64(0, 13, 2, 3, 14, 5, 6, 15), z);
  _mm512_mask_storeu_pd(p, static_cast<__mmask8>(m), a);
  _mm512_mask_storeu_pd(p + 8, static_cast<__mmask8>(m >> 8), b);
  _mm512_mask_storeu_pd(p + 16, static_cast<__mmask8>(m >> 16), c);
}

}  // namespace grainlab::avx512

GRAINLAB_AVX512_WARNINGS_ON
#endif
