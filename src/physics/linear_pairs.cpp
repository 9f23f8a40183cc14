#include "physics/linear_pairs.hpp"

#include "core/avx512.hpp"
#include "core/cpu.hpp"

namespace grainlab {

static_assert(sizeof(LinearContact::History) == 3 * sizeof(Real), "a batch reads 8 histories as 24 doubles");

#ifdef GRAINLAB_HAVE_AVX512

namespace {

GRAINLAB_AVX512_WARNINGS_OFF

using V = __m512d;

using avx512::add;
using avx512::bc;
using avx512::dot3;
using avx512::dvd;
using avx512::mul;
using avx512::sq3;
using avx512::sub;
using avx512::neg;
using avx512::cross;

// The 8 pairs p0 .. p0 + cnt - 1 (cnt <= 8), whose i ends are ii_in[0 .. cnt - 1]. Lines refer to
// System::pair_kernel's scalar loop and LinearContact::evaluate.
GRAINLAB_AVX512_TARGET void batch(const LinearPairArgs& a, std::uint32_t p0, unsigned cnt, const std::uint32_t* ii_in,
                                  VirialSum& virial) {
  using avx512::load_lanes;
  const __mmask8 live = static_cast<__mmask8>((1u << cnt) - 1);
  // The lanes' indices, read one by one (load_scalars): a full batch reads its i ends and
  // partners where they are; a last, partial one pads them, idle lanes repeating lane 0.
  std::uint32_t pad_i[8], pad_j[8], im[8];
  const std::uint32_t* ii = ii_in;
  const std::uint32_t* jj = a.j + p0;
  for (unsigned k = 0; k < 8; ++k) im[k] = a.image[p0 + (k < cnt ? k : 0)];
  if (cnt < 8) {
    for (unsigned k = 0; k < 8; ++k) {
      const unsigned q = k < cnt ? k : 0;
      pad_i[k] = ii_in[q];
      pad_j[k] = a.j[p0 + q];
    }
    ii = pad_i;
    jj = pad_j;
  }
  const V zero = _mm512_setzero_pd(), one = bc(1.0), half = bc(0.5);
  const LinearContact::Params& prm = a.prm;

  // dvec = X[j] + shift - X[i]; reach = R[i] + R[j].
  V xix, xiy, xiz, xjx, xjy, xjz, sx, sy, sz;
  load_lanes(a.x[0].data(), ii, xix, xiy, xiz);
  load_lanes(a.x[0].data(), jj, xjx, xjy, xjz);
  load_lanes(a.shifts[0].data(), im, sx, sy, sz);
  const V dx = sub(add(xjx, sx), xix), dy = sub(add(xjy, sy), xiy), dz = sub(add(xjz, sz), xiz);
  const V ri = avx512::load_scalars(a.radius, ii), rj = avx512::load_scalars(a.radius, jj);
  const V reach = add(ri, rj);
  const V dist2 = sq3(dx, dy, dz);
  // In contact unless dist2 >= reach^2 (so a NaN distance is taken as a contact, as in the loop).
  const __mmask8 touch = _mm512_mask_cmp_pd_mask(live, dist2, mul(reach, reach), _CMP_NGE_UQ);
  const __m128i act = _mm_maskz_loadu_epi8(live, a.active + p0);
  const __mmask8 was = static_cast<__mmask8>(_mm_test_epi8_mask(act, act));
  const __mmask8 reset = static_cast<__mmask8>(live & ~touch & was);  // separated this step: state cleared
  const __mmask8 write = static_cast<__mmask8>(touch | reset);
  if (write == 0) return;
  double* const hist = a.history[p0].shear.data();
  if (touch == 0) {
    avx512::store_rows3(hist, reset, zero, zero, zero);
    avx512::store_rows3(a.f[p0].data(), reset, zero, zero, zero);
    avx512::store_rows3(a.ti[p0].data(), reset, zero, zero, zero);
    avx512::store_rows3(a.tj[p0].data(), reset, zero, zero, zero);
    _mm512_mask_storeu_pd(a.fn + p0, reset, zero);
    _mm512_mask_cvtepi64_storeu_epi8(a.active + p0, reset, _mm512_setzero_si512());
    return;
  }

  // g.n, g.overlap and the lever arms to the contact point.
  const V dist = _mm512_sqrt_pd(dist2);
  const __mmask8 pos = _mm512_cmp_pd_mask(dist, zero, _CMP_GT_OQ);
  const V nx = _mm512_mask_div_pd(one, pos, dx, dist);  // UnitX where dist is not > 0
  const V ny = _mm512_maskz_div_pd(pos, dy, dist);
  const V nz = _mm512_maskz_div_pd(pos, dz, dist);
  const V overlap = sub(reach, dist);
  const V hov = mul(half, overlap);
  const V si = sub(ri, hov), sj = neg(sub(rj, hov));
  const V aix = mul(si, nx), aiy = mul(si, ny), aiz = mul(si, nz);
  const V ajx = mul(sj, nx), ajy = mul(sj, ny), ajz = mul(sj, nz);

  // g.v_rel = V[j] - V[i] (+ W[j] x aj - W[i] x ai).
  V vix, viy, viz, vjx, vjy, vjz;
  load_lanes(a.v[0].data(), ii, vix, viy, viz);
  load_lanes(a.v[0].data(), jj, vjx, vjy, vjz);
  V vx = sub(vjx, vix), vy = sub(vjy, viy), vz = sub(vjz, viz);
  if (a.w) {
    V wix, wiy, wiz, wjx, wjy, wjz, cjx, cjy, cjz, cix, ciy, ciz;
    load_lanes(a.w[0].data(), ii, wix, wiy, wiz);
    load_lanes(a.w[0].data(), jj, wjx, wjy, wjz);
    cross(wjx, wjy, wjz, ajx, ajy, ajz, cjx, cjy, cjz);
    cross(wix, wiy, wiz, aix, aiy, aiz, cix, ciy, ciz);
    vx = add(vx, sub(cjx, cix));
    vy = add(vy, sub(cjy, ciy));
    vz = add(vz, sub(cjz, ciz));
  }
  V mc = zero;
  if (a.uses_mass) {
    const V im_sum = add(avx512::load_scalars(a.inv_mass, ii), avx512::load_scalars(a.inv_mass, jj));
    mc = _mm512_maskz_div_pd(_mm512_cmp_pd_mask(im_sum, zero, _CMP_GT_OQ), one, im_sum);
  }

  // LinearContact::stiffness: r_j <= 0 would be a wall (r_min = length = r_i).
  const __mmask8 wall = _mm512_cmp_pd_mask(rj, zero, _CMP_LE_OQ);
  const V rmin = _mm512_mask_blend_pd(static_cast<__mmask8>(wall | _mm512_cmp_pd_mask(rj, ri, _CMP_NLT_UQ)), rj, ri);
  const V area = a.dim == 3 ? mul(mul(bc(kPi), rmin), rmin) : mul(bc(2.0), rmin);
  const V length = _mm512_mask_blend_pd(wall, reach, ri);
  const V kn = dvd(mul(area, bc(prm.emod)), length);
  const V ks = prm.krat > 0 ? dvd(kn, bc(prm.krat)) : zero;

  // LinearContact::evaluate.
  const V vn = dot3(vx, vy, vz, nx, ny, nz);
  const V vsx = sub(vx, mul(vn, nx)), vsy = sub(vy, mul(vn, ny)), vsz = sub(vz, mul(vn, nz));
  V fsx, fsy, fsz;
  avx512::load_rows3(hist, touch, fsx, fsy, fsz);
  const V old2 = sq3(fsx, fsy, fsz);
  const __mmask8 held = _mm512_cmp_pd_mask(old2, zero, _CMP_GT_OQ);
  if (held) {  // rotated into the current contact plane, its magnitude kept
    const V d = dot3(fsx, fsy, fsz, nx, ny, nz);
    const V px = sub(fsx, mul(d, nx)), py = sub(fsy, mul(d, ny)), pz = sub(fsz, mul(d, nz));
    const V now2 = sq3(px, py, pz);
    const __mmask8 rescale = _mm512_mask_cmp_pd_mask(held, now2, zero, _CMP_GT_OQ);
    const V s = _mm512_sqrt_pd(_mm512_mask_div_pd(one, rescale, old2, now2));
    fsx = _mm512_mask_mov_pd(fsx, held, _mm512_mask_mul_pd(px, rescale, px, s));
    fsy = _mm512_mask_mov_pd(fsy, held, _mm512_mask_mul_pd(py, rescale, py, s));
    fsz = _mm512_mask_mov_pd(fsz, held, _mm512_mask_mul_pd(pz, rescale, pz, s));
  }
  const V ksdt = mul(ks, bc(a.dt));
  fsx = sub(fsx, mul(ksdt, vsx));
  fsy = sub(fsy, mul(ksdt, vsy));
  fsz = sub(fsz, mul(ksdt, vsz));
  const V fn = mul(kn, overlap);
  const V limit = mul(bc(prm.fric), fn);
  const V fs2 = sq3(fsx, fsy, fsz);
  const __mmask8 slide = _mm512_mask_cmp_pd_mask(touch, fs2, mul(limit, limit), _CMP_GT_OQ);
  if (slide) {  // Coulomb: |Fs| = mu Fn
    const __mmask8 nonzero = _mm512_mask_cmp_pd_mask(slide, fs2, zero, _CMP_GT_OQ);
    const V scale = _mm512_maskz_div_pd(nonzero, limit, _mm512_sqrt_pd(fs2));
    fsx = _mm512_mask_mul_pd(fsx, slide, fsx, scale);
    fsy = _mm512_mask_mul_pd(fsy, slide, fsy, scale);
    fsz = _mm512_mask_mul_pd(fsz, slide, fsz, scale);
  }
  avx512::store_rows3(hist, write, _mm512_maskz_mov_pd(touch, fsx), _mm512_maskz_mov_pd(touch, fsy),
                      _mm512_maskz_mov_pd(touch, fsz));
  V fnt = fn;
  if (prm.dn > 0.0) fnt = sub(fnt, mul(mul(bc(2.0 * prm.dn), _mm512_sqrt_pd(mul(mc, kn))), vn));
  fnt = _mm512_mask_mov_pd(fnt, _mm512_cmp_pd_mask(fnt, zero, _CMP_LT_OQ), zero);  // std::max(fnt, 0)
  V fdx = zero, fdy = zero, fdz = zero;
  if (prm.ds > 0.0) {
    const V c = mul(bc(-2.0 * prm.ds), _mm512_sqrt_pd(mul(mc, ks)));
    const __mmask8 stick = static_cast<__mmask8>(~slide);
    fdx = _mm512_maskz_mul_pd(stick, c, vsx);
    fdy = _mm512_maskz_mul_pd(stick, c, vsy);
    fdz = _mm512_maskz_mul_pd(stick, c, vsz);
  }
  // The force on j, fn_total n + fs + f_dash; i receives its negative.
  const V fx = add(add(mul(fnt, nx), fsx), fdx);
  const V fy = add(add(mul(fnt, ny), fsy), fdy);
  const V fz = add(add(mul(fnt, nz), fsz), fdz);
  const V nfx = neg(fx), nfy = neg(fy), nfz = neg(fz);
  avx512::store_rows3(a.f[p0].data(), write, _mm512_maskz_mov_pd(touch, nfx), _mm512_maskz_mov_pd(touch, nfy),
                      _mm512_maskz_mov_pd(touch, nfz));
  V tx, ty, tz;
  cross(aix, aiy, aiz, nfx, nfy, nfz, tx, ty, tz);
  avx512::store_rows3(a.ti[p0].data(), write, _mm512_maskz_mov_pd(touch, tx), _mm512_maskz_mov_pd(touch, ty),
                      _mm512_maskz_mov_pd(touch, tz));
  cross(ajx, ajy, ajz, fx, fy, fz, tx, ty, tz);
  avx512::store_rows3(a.tj[p0].data(), write, _mm512_maskz_mov_pd(touch, tx), _mm512_maskz_mov_pd(touch, ty),
                      _mm512_maskz_mov_pd(touch, tz));
  _mm512_mask_storeu_pd(a.fn + p0, write, _mm512_maskz_mov_pd(touch, fn));
  const __m512i state = _mm512_mask_mov_epi64(_mm512_maskz_mov_epi64(touch, _mm512_set1_epi64(1)), slide,
                                              _mm512_set1_epi64(2));  // 0 apart, 1 in contact, 2 sliding
  _mm512_mask_cvtepi64_storeu_epi8(a.active + p0, write, state);

  if (a.vir) {  // pair after pair, as the loop adds them
    alignas(64) double r[3][8], f[3][8];
    _mm512_store_pd(r[0], dx);
    _mm512_store_pd(r[1], dy);
    _mm512_store_pd(r[2], dz);
    _mm512_store_pd(f[0], fx);
    _mm512_store_pd(f[1], fy);
    _mm512_store_pd(f[2], fz);
    for (unsigned k = 0; k < cnt; ++k) {
      if (!(touch & (1u << k))) continue;
      const Vec3 dvec(r[0][k], r[1][k], r[2][k]), force(f[0][k], f[1][k], f[2][k]);
      virial.add(dvec, a.weigh ? Vec3(virial_share(a.fix[ii[k]], a.fix[jj[k]]) * force) : force);
    }
  }
}

GRAINLAB_AVX512_WARNINGS_ON

}  // namespace

bool linear_pairs_vector() { return cpu_has_avx512(); }

void linear_pairs_avx512(const LinearPairArgs& a, std::size_t begin, std::size_t end, VirialSum& virial) {
  std::uint32_t ii[8];
  unsigned n = 0;
  std::uint32_t p0 = 0;
  const std::uint32_t pend = a.start[end];
  for (std::size_t i = begin; i < end; ++i)
    for (std::uint32_t p = a.start[i]; p < a.start[i + 1]; ++p) {
      if (n == 0) p0 = p;
      ii[n++] = static_cast<std::uint32_t>(i);
      if (n == 8) {
        // The partners of the batch after next: their order is spatial, not sequential, and a
        // miss found only at its load stalls the batch (-7% per particle-step at 10^5 particles).
        for (std::uint32_t q = p0 + 16; q < p0 + 24 && q < pend; ++q) {
          __builtin_prefetch(&a.x[a.j[q]]);
          __builtin_prefetch(&a.v[a.j[q]]);
          if (a.w) __builtin_prefetch(&a.w[a.j[q]]);
        }
        // The history (read) and results (written) of the batch 4 on, 3 lines each: with the
        // partners' loads they are 8 streams of the pair list, which the hardware's prefetch
        // alone left missing (granular_linear at 10^5: +17%; 2 and 8 batches on the same).
        constexpr std::uint32_t kAhead = 32;
        if (p0 + kAhead + 8 <= pend) {
          for (unsigned l = 0; l < 3; ++l) {
            __builtin_prefetch(reinterpret_cast<const char*>(&a.history[p0 + kAhead]) + 64 * l);
            __builtin_prefetch(reinterpret_cast<const char*>(&a.f[p0 + kAhead]) + 64 * l, 1);
            __builtin_prefetch(reinterpret_cast<const char*>(&a.ti[p0 + kAhead]) + 64 * l, 1);
            __builtin_prefetch(reinterpret_cast<const char*>(&a.tj[p0 + kAhead]) + 64 * l, 1);
          }
        }
        batch(a, p0, 8, ii, virial);
        n = 0;
      }
    }
  if (n > 0) batch(a, p0, n, ii, virial);
}

#else

bool linear_pairs_vector() { return false; }
void linear_pairs_avx512(const LinearPairArgs&, std::size_t, std::size_t, VirialSum&) {}

#endif

}  // namespace grainlab
