// The flat joint's element kernel (physics/flat_joint.hpp): one interface's elements for one
// step, kLanes at a time.
//
// Two kernels. The scalar one is the law as written (flat_joint.hpp), element after element with
// branches. Where the CPU has AVX-512 (chosen at run time), each chunk of up to kLanes elements
// is transposed into lanes (one element per lane of a 512-bit vector), updated by one branch-free
// pass whose arithmetic is the scalar kernel's (the same operations in the same order; each
// condition a select of values already computed), and transposed back; the interface's sums
// then take the elements in order. Every operation is an IEEE one, rounded alike in both (the
// build forms no fused multiply-adds), and no lane reads another, so both give the same bits.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <vector>

#if defined(__x86_64__) && defined(__GNUC__)
#include <immintrin.h>
#endif

#include "physics/flat_joint.hpp"

namespace grainlab {

namespace {

constexpr std::size_t kLanes = FlatJoint::kLanes;
constexpr std::size_t kFields = FlatJoint::kShapeFields;

// The law as written (flat_joint.hpp), element after element, with branches: what a CPU without
// AVX-512 runs, and what the AVX-512 kernel must equal bit for bit.
FlatJoint::ElementSums elements_scalar(const FlatJoint::StepFrame& f, const FlatJoint::Params& p, FlatJoint::Element* el,
                                       std::size_t ne) {
  FlatJoint::ElementSums sum;
  const Vec3 n(f.n[0], f.n[1], f.n[2]), t1(f.t1[0], f.t1[1], f.t1[2]), t2(f.t2[0], f.t2[1], f.t2[2]);
  const Vec3 vdt(f.vdt[0], f.vdt[1], f.vdt[2]), dtheta(f.dth[0], f.dth[1], f.dth[2]);
  for (std::size_t k = 0; k < ne; ++k) {
    const FlatJoint::ElementShape& sh = p.shape[k];
    FlatJoint::Element& e = el[k];
    const Vec3 r = f.sp * (sh.u * t1 + sh.v * t2);
    const Vec3 du = vdt + dtheta.cross(r);
    const Real dn = du.dot(n);
    const Vec3 ds = du - dn * n;
    e.gap += dn;
    const Real A = f.sa * sh.area;
    const Real kuu = f.suu * sh.kuu, kvv = f.svv * sh.kvv, kuv = f.suv * sh.kuv;
    rotate_into_plane(e.fs, n);
    rotate_into_plane(e.m, n);
    e.fs -= f.ks * A * ds;
    // Moment of a linear normal-stress field over the element, for a rotation (bu, bv).
    const Real mu_ = kvv * f.bu - kuv * f.bv, mv_ = -kuv * f.bu + kuu * f.bv;
    e.m -= f.kn * (mu_ * t1 + mv_ * t2);
    Real fn = -f.kn * A * e.gap;  // compression positive
    const Real imin = 0.5 * (kuu + kvv) - std::sqrt(0.25 * (kuu - kvv) * (kuu - kvv) + kuv * kuv);
    const Real rmax = f.sp * sh.rmax;
    if (e.flags & kInterfaceBonded) {
      const Real sigma = -fn / A + (imin > 0 ? e.m.norm() * rmax / imin : 0.0);
      std::uint8_t broke = 0;
      if (sigma >= f.ten) broke = kInterfaceBrokeTension;
      else if (e.fs.norm() / A >= f.coh + (fn / A) * f.tan_fa) broke = kInterfaceBrokeShear;
      if (broke) {
        e.flags = static_cast<std::uint8_t>((e.flags & ~kInterfaceBonded) | broke);
        sum.broke |= broke;
      }
    }
    if (!(e.flags & kInterfaceBonded)) {
      if (e.gap >= 0.0) {
        fn = 0.0;
        e.fs.setZero();
        e.m.setZero();
      } else {
        sum.all_open = false;
        if (cap_norm(e.fs, f.fric * fn)) sum.sliding = true;
        if (imin > 0) cap_norm(e.m, fn / A * imin / rmax);
      }
    } else {
      sum.any_bonded = true;
      sum.all_open = false;
    }
    const Vec3 fe = fn * n + e.fs;
    sum.force += fe;
    sum.couple += r.cross(fe) + e.m;
    sum.fn += fn;
  }
  return sum;
}

#if defined(__x86_64__) && defined(__GNUC__)
#define GRAINLAB_AVX512_ELEMENTS 1
#define GRAINLAB_AVX512 __attribute__((target("avx512f,avx512vl,avx512dq")))

// One chunk's elements, by lane. In: the unit shape and the state; out: the updated state, the
// normal force, the centroid, and per lane whether it broke (0, tension 1, shear 2), slides,
// stays bonded, and is closed.
struct Lanes {
  alignas(64) Real u[kLanes], v[kLanes], area[kLanes], kuu[kLanes], kvv[kLanes], kuv[kLanes], rmax[kLanes];
  alignas(64) Real gap[kLanes], fsx[kLanes], fsy[kLanes], fsz[kLanes], mx[kLanes], my[kLanes], mz[kLanes];
  alignas(64) Real bonded[kLanes];  // 1: bonded (in and out), 0: not
  alignas(64) Real fn[kLanes], rx[kLanes], ry[kLanes], rz[kLanes];
  alignas(64) Real broke[kLanes], slides[kLanes], closed[kLanes];
};

// rotate_into_plane (interface_law.hpp) of the vector (x, y, z) in a lane, without branches: it
// is unchanged when zero; otherwise its normal part is removed and its length restored.
[[gnu::always_inline]] inline void turn_into_plane(Real& x, Real& y, Real& z, const Real* n) {
  const Real old2 = x * x + y * y + z * z;
  const Real vn = x * n[0] + y * n[1] + z * n[2];
  const Real wx = x - vn * n[0], wy = y - vn * n[1], wz = z - vn * n[2];
  const Real now2 = wx * wx + wy * wy + wz * wz;
  const Real sc = now2 > 0.0 ? std::sqrt(old2 / (now2 > 0.0 ? now2 : 1.0)) : 1.0;
  x = old2 > 0.0 ? wx * sc : x;
  y = old2 > 0.0 ? wy * sc : y;
  z = old2 > 0.0 ? wz * sc : z;
}

// elements_scalar's update of every lane, each branch a select: lanes past the chunk's elements
// hold a unit shape and an element at rest, and are not read back.
[[gnu::always_inline]] inline void update_lanes(const FlatJoint::StepFrame& __restrict f, Lanes& __restrict L) {
  const Real* const n = f.n;
  const Real* const t1 = f.t1;
  const Real* const t2 = f.t2;
  for (std::size_t l = 0; l < kLanes; ++l) {
    // Centroid and the relative displacement there: du = v dt + dtheta x r.
    const Real rx = f.sp * (L.u[l] * t1[0] + L.v[l] * t2[0]);
    const Real ry = f.sp * (L.u[l] * t1[1] + L.v[l] * t2[1]);
    const Real rz = f.sp * (L.u[l] * t1[2] + L.v[l] * t2[2]);
    const Real dux = f.vdt[0] + (f.dth[1] * rz - f.dth[2] * ry);
    const Real duy = f.vdt[1] + (f.dth[2] * rx - f.dth[0] * rz);
    const Real duz = f.vdt[2] + (f.dth[0] * ry - f.dth[1] * rx);
    const Real dn = dux * n[0] + duy * n[1] + duz * n[2];
    const Real dsx = dux - dn * n[0], dsy = duy - dn * n[1], dsz = duz - dn * n[2];
    const Real gap = L.gap[l] + dn;
    const Real A = f.sa * L.area[l];
    const Real kuu = f.suu * L.kuu[l], kvv = f.svv * L.kvv[l], kuv = f.suv * L.kuv[l];
    Real fsx = L.fsx[l], fsy = L.fsy[l], fsz = L.fsz[l];
    Real mx = L.mx[l], my = L.my[l], mz = L.mz[l];
    turn_into_plane(fsx, fsy, fsz, n);
    turn_into_plane(mx, my, mz, n);
    const Real ksa = f.ks * A;
    fsx = fsx - ksa * dsx;
    fsy = fsy - ksa * dsy;
    fsz = fsz - ksa * dsz;
    // Moment of a linear normal-stress field over the element, for a rotation (bu, bv).
    const Real mu_ = kvv * f.bu - kuv * f.bv, mv_ = -kuv * f.bu + kuu * f.bv;
    mx = mx - f.kn * (mu_ * t1[0] + mv_ * t2[0]);
    my = my - f.kn * (mu_ * t1[1] + mv_ * t2[1]);
    mz = mz - f.kn * (mu_ * t1[2] + mv_ * t2[2]);
    const Real fn = -f.kn * A * gap;  // compression positive
    const Real imin = 0.5 * (kuu + kvv) - std::sqrt(0.25 * (kuu - kvv) * (kuu - kvv) + kuv * kuv);
    const Real rmax = f.sp * L.rmax[l];
    const Real m2 = mx * mx + my * my + mz * mz;
    const Real f2 = fsx * fsx + fsy * fsy + fsz * fsz;
    const Real mnorm = std::sqrt(m2), fnorm = std::sqrt(f2);
    // A bonded element breaks in tension at sigma >= sigma_c, else in shear.
    const Real sigma = -fn / A + (imin > 0 ? mnorm * rmax / (imin > 0 ? imin : 1.0) : 0.0);
    const bool was_bonded = L.bonded[l] != 0.0;
    const bool tension = was_bonded & (sigma >= f.ten);
    const bool shear = was_bonded & !tension & (fnorm / A >= f.coh + (fn / A) * f.tan_fa);
    const bool bonded = was_bonded & !tension & !shear;
    // An unbonded element: open, nothing; closed, Fn with the shear force capped at mu Fn and
    // the moment at the one that keeps the element's normal stress compressive.
    const bool closed = gap < 0.0;
    const Real flim = f.fric * fn;
    const bool slide = !bonded & closed & (f2 > flim * flim);
    const Real fsc = f2 > 0.0 ? flim / (f2 > 0.0 ? fnorm : 1.0) : 0.0;
    const Real mlim = fn / A * imin / (rmax > 0.0 ? rmax : 1.0);
    const bool mcap = !bonded & closed & (imin > 0) & (m2 > mlim * mlim);
    const Real msc = m2 > 0.0 ? mlim / (m2 > 0.0 ? mnorm : 1.0) : 0.0;
    const bool keep = bonded | closed;
    L.fn[l] = keep ? fn : 0.0;
    L.fsx[l] = keep ? (slide ? fsx * fsc : fsx) : 0.0;
    L.fsy[l] = keep ? (slide ? fsy * fsc : fsy) : 0.0;
    L.fsz[l] = keep ? (slide ? fsz * fsc : fsz) : 0.0;
    L.mx[l] = keep ? (mcap ? mx * msc : mx) : 0.0;
    L.my[l] = keep ? (mcap ? my * msc : my) : 0.0;
    L.mz[l] = keep ? (mcap ? mz * msc : mz) : 0.0;
    L.gap[l] = gap;
    L.rx[l] = rx;
    L.ry[l] = ry;
    L.rz[l] = rz;
    L.bonded[l] = bonded ? 1.0 : 0.0;
    L.broke[l] = tension ? 1.0 : shear ? 2.0 : 0.0;
    L.slides[l] = slide ? 1.0 : 0.0;
    L.closed[l] = closed ? 1.0 : 0.0;
  }
}


// GCC 12's AVX-512 headers start masked operations from an undefined vector, which
// -Wmaybe-uninitialized and -Wuninitialized report in every caller.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#pragma GCC diagnostic ignored "-Wuninitialized"

// An element is one cache line: gap, fs, m, then the flags in the low byte of the eighth double.
static_assert(sizeof(FlatJoint::Element) == 64, "the AVX-512 element kernel reads an element as 8 doubles");

// Rows r[0..7] of 8 doubles into columns, in place (its own inverse).
GRAINLAB_AVX512 inline void transpose8(__m512d* r) {
  __m512d t[8], u[8];
  for (int k = 0; k < 4; ++k) {
    t[2 * k] = _mm512_unpacklo_pd(r[2 * k], r[2 * k + 1]);
    t[2 * k + 1] = _mm512_unpackhi_pd(r[2 * k], r[2 * k + 1]);
  }
  for (int h = 0; h < 2; ++h) {  // rows 0-3, then 4-7
    const int o = 4 * h;
    u[o + 0] = _mm512_shuffle_f64x2(t[o + 0], t[o + 2], 0x88);
    u[o + 1] = _mm512_shuffle_f64x2(t[o + 0], t[o + 2], 0xDD);
    u[o + 2] = _mm512_shuffle_f64x2(t[o + 1], t[o + 3], 0x88);
    u[o + 3] = _mm512_shuffle_f64x2(t[o + 1], t[o + 3], 0xDD);
  }
  r[0] = _mm512_shuffle_f64x2(u[0], u[4], 0x88);
  r[4] = _mm512_shuffle_f64x2(u[0], u[4], 0xDD);
  r[2] = _mm512_shuffle_f64x2(u[1], u[5], 0x88);
  r[6] = _mm512_shuffle_f64x2(u[1], u[5], 0xDD);
  r[1] = _mm512_shuffle_f64x2(u[2], u[6], 0x88);
  r[5] = _mm512_shuffle_f64x2(u[2], u[6], 0xDD);
  r[3] = _mm512_shuffle_f64x2(u[3], u[7], 0x88);
  r[7] = _mm512_shuffle_f64x2(u[3], u[7], 0xDD);
}

// Rows r[0 .. m) to elements el[0 .. m). Written out: g++ makes a loop of these stores a memcpy
// through the stack.
GRAINLAB_AVX512 inline void store_rows(FlatJoint::Element* el, const __m512d* r, std::size_t m) {
  if (m == kLanes) {
    _mm512_storeu_pd(&el[0].gap, r[0]);
    _mm512_storeu_pd(&el[1].gap, r[1]);
    _mm512_storeu_pd(&el[2].gap, r[2]);
    _mm512_storeu_pd(&el[3].gap, r[3]);
    _mm512_storeu_pd(&el[4].gap, r[4]);
    _mm512_storeu_pd(&el[5].gap, r[5]);
    _mm512_storeu_pd(&el[6].gap, r[6]);
    _mm512_storeu_pd(&el[7].gap, r[7]);
    return;
  }
  for (std::size_t l = 0; l < m; ++l) _mm512_mask_storeu_pd(&el[l].gap, 0xFF, r[l]);
}

// elements_scalar in lanes: each chunk's elements read as rows and transposed into lanes (and
// back), its shapes read by lane from Params::lanes, so that every access to the lanes is a whole
// vector (a vector read of lanes just written one by one, or the reverse, waits for the stores
// to retire). The sums add each element's row (force, couple, normal force) in element order, as
// elements_scalar does.
GRAINLAB_AVX512 FlatJoint::ElementSums elements_avx512(const FlatJoint::StepFrame& f, const Real* lanes, FlatJoint::Element* el,
                                                       std::size_t ne) {
  FlatJoint::ElementSums sum;
  Lanes L;
  // The row of a lane past the chunk: an element at rest, unbonded and open, as in elements_scalar.
  const __m512d rest_element = _mm512_setr_pd(1.0, 0, 0, 0, 0, 0, 0, 0);
  const __m512d one = _mm512_set1_pd(1.0), two = _mm512_set1_pd(2.0);
  const __m512i bonded_bit = _mm512_set1_epi64(kInterfaceBonded);
  const __m512d nx = _mm512_set1_pd(f.n[0]), ny = _mm512_set1_pd(f.n[1]), nz = _mm512_set1_pd(f.n[2]);
  __m512d acc = _mm512_setzero_pd();  // force, couple, normal force, 0
  __mmask8 broke_t = 0, broke_s = 0, slides = 0, bonded_any = 0, closed_any = 0;
  for (std::size_t c = 0; c < ne; c += kLanes) {
    const std::size_t m = std::min(kLanes, ne - c);
    const auto valid = static_cast<__mmask8>((1u << m) - 1u);
    const Real* const sh = lanes + (c / kLanes) * kFields * kLanes;
    Real* const dst[kFields] = {L.u, L.v, L.area, L.kuu, L.kvv, L.kuv, L.rmax};
    for (std::size_t k = 0; k < kFields; ++k) _mm512_store_pd(dst[k], _mm512_loadu_pd(sh + k * kLanes));
    __m512d r[8];
    for (std::size_t l = 0; l < kLanes; ++l) r[l] = l < m ? _mm512_loadu_pd(&el[c + l].gap) : rest_element;
    transpose8(r);
    _mm512_store_pd(L.gap, r[0]);
    _mm512_store_pd(L.fsx, r[1]);
    _mm512_store_pd(L.fsy, r[2]);
    _mm512_store_pd(L.fsz, r[3]);
    _mm512_store_pd(L.mx, r[4]);
    _mm512_store_pd(L.my, r[5]);
    _mm512_store_pd(L.mz, r[6]);
    const __m512i flags = _mm512_castpd_si512(r[7]);  // the flags in the low byte, the padding above
    _mm512_store_pd(L.bonded, _mm512_maskz_mov_pd(_mm512_test_epi64_mask(flags, bonded_bit), one));
    update_lanes(f, L);
    // The flags of the elements that broke: bonded cleared, the mode set.
    const __m512d mode = _mm512_load_pd(L.broke);
    const __mmask8 t = _mm512_cmp_pd_mask(mode, one, _CMP_EQ_OQ) & valid;
    const __mmask8 s = _mm512_cmp_pd_mask(mode, two, _CMP_EQ_OQ) & valid;
    const __m512i unbonded = _mm512_andnot_si512(bonded_bit, flags);
    __m512i fl = _mm512_mask_or_epi64(flags, t, unbonded, _mm512_set1_epi64(kInterfaceBrokeTension));
    fl = _mm512_mask_or_epi64(fl, s, unbonded, _mm512_set1_epi64(kInterfaceBrokeShear));
    broke_t |= t;
    broke_s |= s;
    slides |= _mm512_cmp_pd_mask(_mm512_load_pd(L.slides), one, _CMP_EQ_OQ) & valid;
    bonded_any |= _mm512_cmp_pd_mask(_mm512_load_pd(L.bonded), one, _CMP_EQ_OQ) & valid;
    closed_any |= _mm512_cmp_pd_mask(_mm512_load_pd(L.closed), one, _CMP_EQ_OQ) & valid;
    const __m512d fsx = _mm512_load_pd(L.fsx), fsy = _mm512_load_pd(L.fsy), fsz = _mm512_load_pd(L.fsz);
    const __m512d mx = _mm512_load_pd(L.mx), my = _mm512_load_pd(L.my), mz = _mm512_load_pd(L.mz);
    const __m512d fn = _mm512_load_pd(L.fn);
    r[0] = _mm512_load_pd(L.gap);
    r[1] = fsx;
    r[2] = fsy;
    r[3] = fsz;
    r[4] = mx;
    r[5] = my;
    r[6] = mz;
    r[7] = _mm512_castsi512_pd(fl);
    transpose8(r);
    store_rows(&el[c], r, m);
    // Each element's force fe = fn n + fs, couple r x fe + m and normal force, as rows.
    const __m512d rx = _mm512_load_pd(L.rx), ry = _mm512_load_pd(L.ry), rz = _mm512_load_pd(L.rz);
    const __m512d fex = _mm512_add_pd(_mm512_mul_pd(fn, nx), fsx);
    const __m512d fey = _mm512_add_pd(_mm512_mul_pd(fn, ny), fsy);
    const __m512d fez = _mm512_add_pd(_mm512_mul_pd(fn, nz), fsz);
    r[0] = fex;
    r[1] = fey;
    r[2] = fez;
    r[3] = _mm512_add_pd(_mm512_sub_pd(_mm512_mul_pd(ry, fez), _mm512_mul_pd(rz, fey)), mx);
    r[4] = _mm512_add_pd(_mm512_sub_pd(_mm512_mul_pd(rz, fex), _mm512_mul_pd(rx, fez)), my);
    r[5] = _mm512_add_pd(_mm512_sub_pd(_mm512_mul_pd(rx, fey), _mm512_mul_pd(ry, fex)), mz);
    r[6] = fn;
    r[7] = _mm512_setzero_pd();
    transpose8(r);
    for (std::size_t l = 0; l < kLanes; ++l) acc = _mm512_mask_add_pd(acc, l < m ? 0xFF : 0, acc, r[l]);
  }
  alignas(64) Real a[8];
  _mm512_store_pd(a, acc);
  sum.force = Vec3(a[0], a[1], a[2]);
  sum.couple = Vec3(a[3], a[4], a[5]);
  sum.fn = a[6];
  sum.broke = static_cast<std::uint8_t>((broke_t ? kInterfaceBrokeTension : 0) | (broke_s ? kInterfaceBrokeShear : 0));
  sum.sliding = slides != 0;
  sum.any_bonded = bonded_any != 0;
  sum.all_open = (bonded_any | closed_any) == 0;
  return sum;
}

#pragma GCC diagnostic pop

bool cpu_has_avx512_elements() {
  static const bool has = __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512vl") &&
                          __builtin_cpu_supports("avx512dq");
  return has;
}
#endif

}  // namespace

FlatJoint::ElementSums FlatJoint::step_elements(const StepFrame& f, const Params& p, Element* el, std::size_t ne,
                                                Kernel kernel) {
#ifdef GRAINLAB_AVX512_ELEMENTS
  if (kernel == Kernel::kBest && cpu_has_avx512_elements()) {
    // p.lanes as lane_shapes makes it (a Params whose shapes were set without it gets its own).
    if (p.lanes.size() == (ne + kLanes - 1) / kLanes * kFields * kLanes) return elements_avx512(f, p.lanes.data(), el, ne);
    Params q;
    q.shape = p.shape;
    lane_shapes(q);
    return elements_avx512(f, q.lanes.data(), el, ne);
  }
#else
  (void)kernel;
#endif
  return elements_scalar(f, p, el, ne);
}

}  // namespace grainlab
