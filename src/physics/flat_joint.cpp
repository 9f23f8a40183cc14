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

// A vector of 8 lanes and the operations the kernel takes from it, named as in elements_scalar.
using V = __m512d;
using M = __mmask8;
GRAINLAB_AVX512 inline V bc(Real x) { return _mm512_set1_pd(x); }
GRAINLAB_AVX512 inline V add(V a, V b) { return _mm512_add_pd(a, b); }
GRAINLAB_AVX512 inline V sub(V a, V b) { return _mm512_sub_pd(a, b); }
GRAINLAB_AVX512 inline V mul(V a, V b) { return _mm512_mul_pd(a, b); }
GRAINLAB_AVX512 inline V dvd(V a, V b) { return _mm512_div_pd(a, b); }
GRAINLAB_AVX512 inline V sq3(V x, V y, V z) { return add(add(mul(x, x), mul(y, y)), mul(z, z)); }  // x x + y y + z z
GRAINLAB_AVX512 inline V dot3(V x, V y, V z, V a, V b, V c) { return add(add(mul(x, a), mul(y, b)), mul(z, c)); }
GRAINLAB_AVX512 inline M gt(V a, V b) { return _mm512_cmp_pd_mask(a, b, _CMP_GT_OQ); }
GRAINLAB_AVX512 inline M ge(V a, V b) { return _mm512_cmp_pd_mask(a, b, _CMP_GE_OQ); }
GRAINLAB_AVX512 inline M lt(V a, V b) { return _mm512_cmp_pd_mask(a, b, _CMP_LT_OQ); }
GRAINLAB_AVX512 inline V pick(M c, V yes, V no) { return _mm512_mask_blend_pd(c, no, yes); }  // c ? yes : no

// rotate_into_plane (interface_law.hpp) of the vectors (x, y, z) in the lanes: unchanged when
// zero; otherwise the normal part removed and the length restored.
GRAINLAB_AVX512 inline void turn_into_plane(V& x, V& y, V& z, V nx, V ny, V nz) {
  const V zero = _mm512_setzero_pd(), one = bc(1.0);
  const V old2 = sq3(x, y, z);
  const V vn = dot3(x, y, z, nx, ny, nz);
  const V wx = sub(x, mul(vn, nx)), wy = sub(y, mul(vn, ny)), wz = sub(z, mul(vn, nz));
  const V now2 = sq3(wx, wy, wz);
  const M moved = gt(now2, zero);
  const V sc = pick(moved, _mm512_sqrt_pd(dvd(old2, pick(moved, now2, one))), one);
  const M nonzero = gt(old2, zero);
  x = pick(nonzero, mul(wx, sc), x);
  y = pick(nonzero, mul(wy, sc), y);
  z = pick(nonzero, mul(wz, sc), z);
}

// elements_scalar 8 elements at a time, one per lane: each chunk's elements read as rows and
// transposed into lanes (and back), its shapes read by lane from Params::lanes, every branch of
// the law a select of values already computed (so lanes compute what elements_scalar skips, with
// divisions by 1 where it would not divide). The sums add each element's row (force, couple,
// normal force) in element order, as elements_scalar does.
GRAINLAB_AVX512 FlatJoint::ElementSums elements_avx512(const FlatJoint::StepFrame& f, const Real* lanes, FlatJoint::Element* el,
                                                       std::size_t ne) {
  FlatJoint::ElementSums sum;
  // The row of a lane past the chunk: an element at rest, unbonded and open.
  const V rest_element = _mm512_setr_pd(1.0, 0, 0, 0, 0, 0, 0, 0);
  const V zero = _mm512_setzero_pd(), one = bc(1.0);
  const __m512i bonded_bit = _mm512_set1_epi64(kInterfaceBonded);
  const V nx = bc(f.n[0]), ny = bc(f.n[1]), nz = bc(f.n[2]);
  const V t1x = bc(f.t1[0]), t1y = bc(f.t1[1]), t1z = bc(f.t1[2]);
  const V t2x = bc(f.t2[0]), t2y = bc(f.t2[1]), t2z = bc(f.t2[2]);
  const V vdtx = bc(f.vdt[0]), vdty = bc(f.vdt[1]), vdtz = bc(f.vdt[2]);
  const V dthx = bc(f.dth[0]), dthy = bc(f.dth[1]), dthz = bc(f.dth[2]);
  const V bu = bc(f.bu), bv = bc(f.bv), kn = bc(f.kn), neg_kn = bc(-f.kn), ks = bc(f.ks);
  const V sa = bc(f.sa), sp = bc(f.sp), suu = bc(f.suu), svv = bc(f.svv), suv = bc(f.suv);
  const V fric = bc(f.fric), ten = bc(f.ten), coh = bc(f.coh), tan_fa = bc(f.tan_fa);
  V acc = zero;  // force, couple, normal force, 0
  M broke_t = 0, broke_s = 0, slides = 0, bonded_any = 0, closed_any = 0;
  for (std::size_t c = 0; c < ne; c += kLanes) {
    const std::size_t m = std::min(kLanes, ne - c);
    const auto valid = static_cast<M>((1u << m) - 1u);
    const Real* const sh = lanes + (c / kLanes) * kFields * kLanes;
    V r[8];
    for (std::size_t l = 0; l < kLanes; ++l) r[l] = l < m ? _mm512_loadu_pd(&el[c + l].gap) : rest_element;
    transpose8(r);
    const __m512i flags = _mm512_castpd_si512(r[7]);  // the flags in the low byte, the padding above
    const M was_bonded = _mm512_test_epi64_mask(flags, bonded_bit);

    // Centroid and the relative displacement there: du = v dt + dtheta x r.
    const V u = _mm512_loadu_pd(sh), v = _mm512_loadu_pd(sh + kLanes);
    const V rx = mul(sp, add(mul(u, t1x), mul(v, t2x)));
    const V ry = mul(sp, add(mul(u, t1y), mul(v, t2y)));
    const V rz = mul(sp, add(mul(u, t1z), mul(v, t2z)));
    const V dux = add(vdtx, sub(mul(dthy, rz), mul(dthz, ry)));
    const V duy = add(vdty, sub(mul(dthz, rx), mul(dthx, rz)));
    const V duz = add(vdtz, sub(mul(dthx, ry), mul(dthy, rx)));
    const V dn = dot3(dux, duy, duz, nx, ny, nz);
    const V dsx = sub(dux, mul(dn, nx)), dsy = sub(duy, mul(dn, ny)), dsz = sub(duz, mul(dn, nz));
    const V gap = add(r[0], dn);
    const V A = mul(sa, _mm512_loadu_pd(sh + 2 * kLanes));
    const V kuu = mul(suu, _mm512_loadu_pd(sh + 3 * kLanes));
    const V kvv = mul(svv, _mm512_loadu_pd(sh + 4 * kLanes));
    const V kuv = mul(suv, _mm512_loadu_pd(sh + 5 * kLanes));
    V fsx = r[1], fsy = r[2], fsz = r[3], mx = r[4], my = r[5], mz = r[6];
    turn_into_plane(fsx, fsy, fsz, nx, ny, nz);
    turn_into_plane(mx, my, mz, nx, ny, nz);
    const V ksa = mul(ks, A);
    fsx = sub(fsx, mul(ksa, dsx));
    fsy = sub(fsy, mul(ksa, dsy));
    fsz = sub(fsz, mul(ksa, dsz));
    // Moment of a linear normal-stress field over the element, for a rotation (bu, bv); -kuv bu
    // + kuu bv is kuu bv - kuv bu to the bit.
    const V mu_ = sub(mul(kvv, bu), mul(kuv, bv)), mv_ = sub(mul(kuu, bv), mul(kuv, bu));
    mx = sub(mx, mul(kn, add(mul(mu_, t1x), mul(mv_, t2x))));
    my = sub(my, mul(kn, add(mul(mu_, t1y), mul(mv_, t2y))));
    mz = sub(mz, mul(kn, add(mul(mu_, t1z), mul(mv_, t2z))));
    const V fn = mul(mul(neg_kn, A), gap);  // compression positive
    const V dk = sub(kuu, kvv);
    const V imin = sub(mul(bc(0.5), add(kuu, kvv)), _mm512_sqrt_pd(add(mul(mul(bc(0.25), dk), dk), mul(kuv, kuv))));
    const V rmax = mul(sp, _mm512_loadu_pd(sh + 6 * kLanes));
    const M has_imin = gt(imin, zero);
    const V m2 = sq3(mx, my, mz), f2 = sq3(fsx, fsy, fsz);
    const V mnorm = _mm512_sqrt_pd(m2), fnorm = _mm512_sqrt_pd(f2);
    // A bonded element breaks in tension at sigma >= sigma_c, else in shear.
    const V fn_a = dvd(fn, A);
    const V sigma = add(dvd(sub(zero, fn), A), _mm512_maskz_mov_pd(has_imin, dvd(mul(mnorm, rmax), pick(has_imin, imin, one))));
    const M tension = was_bonded & ge(sigma, ten);
    const M shear = was_bonded & ~tension & ge(dvd(fnorm, A), add(coh, mul(fn_a, tan_fa)));
    const M bonded = was_bonded & ~tension & ~shear;
    // An unbonded element: open, nothing; closed, Fn with the shear force capped at mu Fn and
    // the moment at the one that keeps the element's normal stress compressive.
    const M closed = lt(gap, zero);
    const V flim = mul(fric, fn);
    const M slide = ~bonded & closed & gt(f2, mul(flim, flim));
    const V fsc = _mm512_maskz_mov_pd(gt(f2, zero), dvd(flim, pick(gt(f2, zero), fnorm, one)));
    const V mlim = dvd(mul(fn_a, imin), pick(gt(rmax, zero), rmax, one));
    const M mcap = ~bonded & closed & has_imin & gt(m2, mul(mlim, mlim));
    const V msc = _mm512_maskz_mov_pd(gt(m2, zero), dvd(mlim, pick(gt(m2, zero), mnorm, one)));
    const M keep = bonded | closed;
    const V fn_e = _mm512_maskz_mov_pd(keep, fn);
    fsx = _mm512_maskz_mov_pd(keep, pick(slide, mul(fsx, fsc), fsx));
    fsy = _mm512_maskz_mov_pd(keep, pick(slide, mul(fsy, fsc), fsy));
    fsz = _mm512_maskz_mov_pd(keep, pick(slide, mul(fsz, fsc), fsz));
    mx = _mm512_maskz_mov_pd(keep, pick(mcap, mul(mx, msc), mx));
    my = _mm512_maskz_mov_pd(keep, pick(mcap, mul(my, msc), my));
    mz = _mm512_maskz_mov_pd(keep, pick(mcap, mul(mz, msc), mz));

    // The flags of the elements that broke: bonded cleared, the mode set.
    const __m512i unbonded = _mm512_andnot_si512(bonded_bit, flags);
    __m512i fl = _mm512_mask_or_epi64(flags, tension, unbonded, _mm512_set1_epi64(kInterfaceBrokeTension));
    fl = _mm512_mask_or_epi64(fl, shear, unbonded, _mm512_set1_epi64(kInterfaceBrokeShear));
    broke_t |= tension & valid;
    broke_s |= shear & valid;
    slides |= slide & valid;
    bonded_any |= bonded & valid;
    closed_any |= closed & valid;
    r[0] = gap;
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
    const V fex = add(mul(fn_e, nx), fsx), fey = add(mul(fn_e, ny), fsy), fez = add(mul(fn_e, nz), fsz);
    r[0] = fex;
    r[1] = fey;
    r[2] = fez;
    r[3] = add(sub(mul(ry, fez), mul(rz, fey)), mx);
    r[4] = add(sub(mul(rz, fex), mul(rx, fez)), my);
    r[5] = add(sub(mul(rx, fey), mul(ry, fex)), mz);
    r[6] = fn_e;
    r[7] = zero;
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
