// The flat joint's element kernels (physics/flat_joint.hpp): the elements of up to eight
// interfaces for one step.
//
// The scalar kernel is the law as written, element after element with branches. Where the CPU
// has AVX-512 (chosen at run time), step_elements8 puts one interface in each lane of 512-bit
// vectors and takes their elements in turn, each branch of the law a select of values already
// computed; elements are read as rows of 8 doubles and transposed into lanes and back. It does
// the scalar kernel's operations in the same order and sums each interface's elements in element
// order; every operation is an IEEE one, rounded alike (the build forms no fused multiply-adds),
// and no lane reads another, so an interface gets the scalar kernel's bits whatever its batch.
#include <cmath>
#include <cstddef>
#include <cstdint>

#if defined(__x86_64__) && defined(__GNUC__)
#include <immintrin.h>
#endif

#include "core/avx512.hpp"
#include "core/cpu.hpp"
#include "physics/flat_joint.hpp"

namespace grainlab {

namespace {

constexpr std::size_t kLanes = FlatJoint::kLanes;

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
      // sigma = sn + |M| r_max / I_min >= sigma_c with the normal stress sn = -Fn / A = kn g:
      // |M| r_max >= q I_min for q = sigma_c - sn, true for q <= 0 and compared squared
      // otherwise; shear |Fs| / A >= c - sn tan(phi) likewise (no square root, no division).
      const Real sn = f.kn * e.gap;
      const Real q = f.ten - sn, qi = q * imin;
      const Real cs = f.coh - sn * f.tan_fa, ca = cs * A;
      std::uint8_t broke = 0;
      if (q <= 0.0 || (imin > 0 && e.m.squaredNorm() * (rmax * rmax) >= qi * qi)) broke = kInterfaceBrokeTension;
      else if (cs <= 0.0 || e.fs.squaredNorm() >= ca * ca) broke = kInterfaceBrokeShear;
      if (broke) {
        e.flags = static_cast<std::uint8_t>((e.flags & ~kInterfaceBonded) | broke);
        sum.res.broke |= broke;
      }
    }
    if (!(e.flags & kInterfaceBonded)) {
      if (e.gap >= 0.0) {
        fn = 0.0;
        e.fs.setZero();
        e.m.setZero();
      } else {
        sum.all_open = false;
        if (cap_norm(e.fs, f.fric * fn)) sum.res.sliding = true;
        if (imin > 0) cap_norm(e.m, fn / A * imin / rmax);
      }
    } else {
      sum.any_bonded = true;
      sum.all_open = false;
    }
    const Vec3 fe = fn * n + e.fs;
    sum.res.force += fe;
    sum.res.moment += r.cross(fe) + e.m;
    sum.res.fn += fn;
  }
  return sum;
}

#if defined(__x86_64__) && defined(__GNUC__)
#define GRAINLAB_AVX512_ELEMENTS 1
#define GRAINLAB_AVX512 GRAINLAB_AVX512_TARGET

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

// A vector of 8 lanes and the operations the kernel takes from it, named as in elements_scalar.
using V = __m512d;
using M = __mmask8;
using avx512::add;
using avx512::bc;
using avx512::dot3;
using avx512::dvd;
using avx512::mul;
using avx512::sq3;
using avx512::sub;
GRAINLAB_AVX512 inline M gt(V a, V b) { return _mm512_cmp_pd_mask(a, b, _CMP_GT_OQ); }
GRAINLAB_AVX512 inline M ge(V a, V b) { return _mm512_cmp_pd_mask(a, b, _CMP_GE_OQ); }
GRAINLAB_AVX512 inline M lt(V a, V b) { return _mm512_cmp_pd_mask(a, b, _CMP_LT_OQ); }
GRAINLAB_AVX512 inline M le(V a, V b) { return _mm512_cmp_pd_mask(a, b, _CMP_LE_OQ); }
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

// What the element update reads of the interfaces' frames (StepFrame), a value per lane: the
// same in every lane (elements_avx512, one interface) or one interface's per lane
// (step_elements8).
struct FrameV {
  V nx, ny, nz, t1x, t1y, t1z, t2x, t2y, t2z, vdtx, vdty, vdtz, dthx, dthy, dthz;
  V bu, bv, kn, ks, sa, sp, suu, svv, suv, fric, ten, coh, tan_fa;
};
// An element's unit shape (ElementShape), a value per lane.
struct ShapeV {
  V u, v, area, kuu, kvv, kuv, rmax;
};
// What an element's update gives besides its new state: its normal force and centroid, and
// which lanes broke in tension or shear, slide, stay bonded, and are closed.
struct ElementV {
  V fn, rx, ry, rz;
  M tension, shear, slide, bonded, closed;
};

// elements_scalar's update of one element in every lane, each branch of the law a select of
// values already computed (so a lane computes what elements_scalar skips, with divisions by 1
// where it would not divide). r: the lanes' elements transposed (gap, fs, m, then the flags word),
// updated in place.
GRAINLAB_AVX512 inline ElementV update_element(const FrameV& F, const ShapeV& S, V* r) {
  const V zero = _mm512_setzero_pd(), one = bc(1.0);
  const __m512i bonded_bit = _mm512_set1_epi64(kInterfaceBonded);
  const __m512i flags = _mm512_castpd_si512(r[7]);  // the flags in the low byte, the padding above
  const M was_bonded = _mm512_test_epi64_mask(flags, bonded_bit);
  ElementV o;
  // Centroid and the relative displacement there: du = v dt + dtheta x r.
  o.rx = mul(F.sp, add(mul(S.u, F.t1x), mul(S.v, F.t2x)));
  o.ry = mul(F.sp, add(mul(S.u, F.t1y), mul(S.v, F.t2y)));
  o.rz = mul(F.sp, add(mul(S.u, F.t1z), mul(S.v, F.t2z)));
  const V dux = add(F.vdtx, sub(mul(F.dthy, o.rz), mul(F.dthz, o.ry)));
  const V duy = add(F.vdty, sub(mul(F.dthz, o.rx), mul(F.dthx, o.rz)));
  const V duz = add(F.vdtz, sub(mul(F.dthx, o.ry), mul(F.dthy, o.rx)));
  const V dn = dot3(dux, duy, duz, F.nx, F.ny, F.nz);
  const V dsx = sub(dux, mul(dn, F.nx)), dsy = sub(duy, mul(dn, F.ny)), dsz = sub(duz, mul(dn, F.nz));
  const V gap = add(r[0], dn);
  const V A = mul(F.sa, S.area);
  const V kuu = mul(F.suu, S.kuu), kvv = mul(F.svv, S.kvv), kuv = mul(F.suv, S.kuv);
  V fsx = r[1], fsy = r[2], fsz = r[3], mx = r[4], my = r[5], mz = r[6];
  turn_into_plane(fsx, fsy, fsz, F.nx, F.ny, F.nz);
  turn_into_plane(mx, my, mz, F.nx, F.ny, F.nz);
  const V ksa = mul(F.ks, A);
  fsx = sub(fsx, mul(ksa, dsx));
  fsy = sub(fsy, mul(ksa, dsy));
  fsz = sub(fsz, mul(ksa, dsz));
  // Moment of a linear normal-stress field over the element, for a rotation (bu, bv); -kuv bu
  // + kuu bv is kuu bv - kuv bu to the bit.
  const V mu_ = sub(mul(kvv, F.bu), mul(kuv, F.bv)), mv_ = sub(mul(kuu, F.bv), mul(kuv, F.bu));
  mx = sub(mx, mul(F.kn, add(mul(mu_, F.t1x), mul(mv_, F.t2x))));
  my = sub(my, mul(F.kn, add(mul(mu_, F.t1y), mul(mv_, F.t2y))));
  mz = sub(mz, mul(F.kn, add(mul(mu_, F.t1z), mul(mv_, F.t2z))));
  const V fn = mul(mul(sub(zero, F.kn), A), gap);  // compression positive
  const V dk = sub(kuu, kvv);
  const V imin = sub(mul(bc(0.5), add(kuu, kvv)), _mm512_sqrt_pd(add(mul(mul(bc(0.25), dk), dk), mul(kuv, kuv))));
  const V rmax = mul(F.sp, S.rmax);
  const M has_imin = gt(imin, zero);
  const V m2 = sq3(mx, my, mz), f2 = sq3(fsx, fsy, fsz);
  // A bonded element breaks in tension, else in shear, as elements_scalar tests it. Lanes of no
  // bonded element skip the tests, lanes of no closed unbonded one the caps: their values would
  // not be used.
  o.tension = o.shear = 0;
  if (was_bonded) {
    const V sn = mul(F.kn, gap);
    const V q = sub(F.ten, sn), qi = mul(q, imin);
    const V cs = sub(F.coh, mul(sn, F.tan_fa)), ca = mul(cs, A);
    o.tension = was_bonded & (le(q, zero) | (has_imin & ge(mul(m2, mul(rmax, rmax)), mul(qi, qi))));
    o.shear = was_bonded & ~o.tension & (le(cs, zero) | ge(f2, mul(ca, ca)));
  }
  o.bonded = was_bonded & ~o.tension & ~o.shear;
  // An unbonded element: open, nothing; closed, Fn with the shear force capped at mu Fn and the
  // moment at the one that keeps the element's normal stress compressive.
  o.closed = lt(gap, zero);
  o.slide = 0;
  M mcap = 0;
  V fsc = zero, msc = zero;
  if (~o.bonded & o.closed) {
    const V fnorm = _mm512_sqrt_pd(f2), mnorm = _mm512_sqrt_pd(m2), fn_a = dvd(fn, A);
    const V flim = mul(F.fric, fn);
    o.slide = ~o.bonded & o.closed & gt(f2, mul(flim, flim));
    fsc = _mm512_maskz_mov_pd(gt(f2, zero), dvd(flim, pick(gt(f2, zero), fnorm, one)));
    const V mlim = dvd(mul(fn_a, imin), pick(gt(rmax, zero), rmax, one));
    mcap = ~o.bonded & o.closed & has_imin & gt(m2, mul(mlim, mlim));
    msc = _mm512_maskz_mov_pd(gt(m2, zero), dvd(mlim, pick(gt(m2, zero), mnorm, one)));
  }
  const M keep = o.bonded | o.closed;
  o.fn = _mm512_maskz_mov_pd(keep, fn);
  // The flags of the elements that broke: bonded cleared, the mode set.
  const __m512i unbonded = _mm512_andnot_si512(bonded_bit, flags);
  __m512i fl = _mm512_mask_or_epi64(flags, o.tension, unbonded, _mm512_set1_epi64(kInterfaceBrokeTension));
  fl = _mm512_mask_or_epi64(fl, o.shear, unbonded, _mm512_set1_epi64(kInterfaceBrokeShear));
  r[0] = gap;
  r[1] = _mm512_maskz_mov_pd(keep, pick(o.slide, mul(fsx, fsc), fsx));
  r[2] = _mm512_maskz_mov_pd(keep, pick(o.slide, mul(fsy, fsc), fsy));
  r[3] = _mm512_maskz_mov_pd(keep, pick(o.slide, mul(fsz, fsc), fsz));
  r[4] = _mm512_maskz_mov_pd(keep, pick(mcap, mul(mx, msc), mx));
  r[5] = _mm512_maskz_mov_pd(keep, pick(mcap, mul(my, msc), my));
  r[6] = _mm512_maskz_mov_pd(keep, pick(mcap, mul(mz, msc), mz));
  r[7] = _mm512_castsi512_pd(fl);
  return o;
}

// An element's force fe = fn n + fs and couple r x fe + m in the lanes, from its updated state r
// (update_element) and e: x, y, z of each in out[0 .. 6), then the normal force.
GRAINLAB_AVX512 inline void element_sums(const FrameV& F, const V* r, const ElementV& e, V* out) {
  const V fex = add(mul(e.fn, F.nx), r[1]), fey = add(mul(e.fn, F.ny), r[2]), fez = add(mul(e.fn, F.nz), r[3]);
  out[0] = fex;
  out[1] = fey;
  out[2] = fez;
  out[3] = add(sub(mul(e.ry, fez), mul(e.rz, fey)), r[4]);
  out[4] = add(sub(mul(e.rz, fex), mul(e.rx, fez)), r[5]);
  out[5] = add(sub(mul(e.rx, fey), mul(e.ry, fex)), r[6]);
  out[6] = e.fn;
}

// The row of a lane past the batch: an element at rest, unbonded and open.
GRAINLAB_AVX512 inline V rest_element() { return _mm512_setr_pd(1.0, 0, 0, 0, 0, 0, 0, 0); }

// Interfaces f[0 .. count) in lanes, their elements in element order (each element of every
// lane in one vector), each lane's sums kept in its lane.
GRAINLAB_AVX512 void elements8_avx512(const FlatJoint::StepFrame* f, const FlatJoint::Params& p, FlatJoint::Element* const* el,
                                      std::size_t ne, std::size_t count, FlatJoint::ElementSums* out) {
  static_assert(sizeof(FlatJoint::StepFrame) == 28 * sizeof(Real), "step_elements8 reads a frame as 28 doubles");
  // The frames as rows of 28 doubles, transposed in four groups of 8 fields; a lane past count
  // repeats frame 0 (its elements are at rest and not stored).
  V fr[32];
  for (int g = 0; g < 4; ++g) {
    V rows[8];
    for (std::size_t l = 0; l < kLanes; ++l) {
      const Real* const base = reinterpret_cast<const Real*>(&f[l < count ? l : 0]) + 8 * g;
      rows[l] = g < 3 ? _mm512_loadu_pd(base) : _mm512_maskz_loadu_pd(0x0F, base);
    }
    transpose8(rows);
    for (int k = 0; k < 8; ++k) fr[8 * g + k] = rows[k];
  }
  const FrameV F{fr[0],  fr[1],  fr[2],  fr[3],  fr[4],  fr[5],  fr[6],  fr[7],  fr[8],  fr[9],
                 fr[10], fr[11], fr[12], fr[13], fr[14], fr[15], fr[16], fr[17], fr[18], fr[19],
                 fr[20], fr[21], fr[22], fr[23], fr[24], fr[25], fr[26], fr[27]};
  V acc[7];
  for (V& a : acc) a = _mm512_setzero_pd();
  M broke_t = 0, broke_s = 0, slides = 0, bonded_any = 0, closed_any = 0;
  for (std::size_t k = 0; k < ne; ++k) {
    const FlatJoint::ElementShape& sh = p.shape[k];
    const ShapeV S{bc(sh.u), bc(sh.v), bc(sh.area), bc(sh.kuu), bc(sh.kvv), bc(sh.kuv), bc(sh.rmax)};
    V r[8];
    for (std::size_t l = 0; l < kLanes; ++l) r[l] = l < count ? _mm512_loadu_pd(&el[l][k].gap) : rest_element();
    transpose8(r);
    const ElementV e = update_element(F, S, r);
    broke_t |= e.tension;
    broke_s |= e.shear;
    slides |= e.slide;
    bonded_any |= e.bonded;
    closed_any |= e.closed;
    V sums[7];
    element_sums(F, r, e, sums);
    for (int q = 0; q < 7; ++q) acc[q] = add(acc[q], sums[q]);
    transpose8(r);
    for (std::size_t l = 0; l < count; ++l) _mm512_storeu_pd(&el[l][k].gap, r[l]);
  }
  V rows[8] = {acc[0], acc[1], acc[2], acc[3], acc[4], acc[5], acc[6], _mm512_setzero_pd()};
  transpose8(rows);
  for (std::size_t l = 0; l < count; ++l) {
    alignas(64) Real a[8];
    _mm512_store_pd(a, rows[l]);
    FlatJoint::ElementSums& sum = out[l];
    sum.res.force = Vec3(a[0], a[1], a[2]);
    sum.res.moment = Vec3(a[3], a[4], a[5]);
    sum.res.fn = a[6];
    const M bit = static_cast<M>(1u << l);
    sum.res.broke = static_cast<std::uint8_t>((broke_t & bit ? kInterfaceBrokeTension : 0) | (broke_s & bit ? kInterfaceBrokeShear : 0));
    sum.res.sliding = (slides & bit) != 0;
    sum.any_bonded = (bonded_any & bit) != 0;
    sum.all_open = ((bonded_any | closed_any) & bit) == 0;
  }
}

#pragma GCC diagnostic pop

#endif

}  // namespace

FlatJoint::ElementSums FlatJoint::step_elements(const StepFrame& f, const Params& p, Element* el, std::size_t ne) {
  return elements_scalar(f, p, el, ne);
}

bool FlatJoint::batches() {
#ifdef GRAINLAB_AVX512_ELEMENTS
  return cpu_has_avx512();
#else
  return false;
#endif
}

void FlatJoint::step_elements8(const StepFrame* f, const Params& p, Element* const* el, std::size_t count, ElementSums* out) {
#ifdef GRAINLAB_AVX512_ELEMENTS
  if (cpu_has_avx512()) {
    elements8_avx512(f, p, el, p.shape.size(), count, out);
    return;
  }
#endif
  for (std::size_t q = 0; q < count; ++q) out[q] = elements_scalar(f[q], p, el[q], p.shape.size());
}

}  // namespace grainlab
