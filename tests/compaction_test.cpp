// The compaction analysis of seed 002 (analysis/compaction.hpp): PCHIP keeps monotone data
// monotone and reproduces cubics' nodes and lines, the Eq. (13) and Eq. (14) fits recover the
// parameters of Table 3 from curves made with them, the void peak, and Marshall's Eq. (15).
#include <gtest/gtest.h>

#include <cmath>

#include "analysis/compaction.hpp"

using namespace grainlab;

TEST(Compaction, PchipIsExactForLinesAndKeepsMonotoneDataMonotone) {
  const std::vector<double> x = {0.0, 0.1, 0.25, 0.3, 0.7, 1.0};
  std::vector<double> lin, step = {0, 0, 0.1, 0.9, 1.0, 1.0};
  for (double v : x) lin.push_back(2.0 - 3.0 * v);
  std::vector<double> xq;
  for (int k = 0; k <= 200; ++k) xq.push_back(-0.1 + 1.2 * k / 200.0);
  const auto yl = pchip(x, lin, xq), ys = pchip(x, step, xq), at_nodes = pchip(x, step, x);
  for (std::size_t q = 0; q < xq.size(); ++q) {
    const double t = std::clamp(xq[q], 0.0, 1.0);
    EXPECT_NEAR(yl[q], 2.0 - 3.0 * t, 1e-12);
    // No overshoot: between 0 and 1, and never decreasing.
    EXPECT_GE(ys[q], -1e-15);
    EXPECT_LE(ys[q], 1.0 + 1e-15);
    if (q) {
      EXPECT_GE(ys[q], ys[q - 1] - 1e-15);
    }
  }
  for (std::size_t k = 0; k < x.size(); ++k) EXPECT_DOUBLE_EQ(at_nodes[k], step[k]);
  // A flat stretch stays flat.
  EXPECT_DOUBLE_EQ(pchip(x, step, {0.05})[0], 0.0);
}

TEST(Compaction, Eq13And14FitsRecoverTable3) {
  // nu = 0.34 of Table 3: alpha 1.35, n 1.80; Delta_th 0.28, S0 1.93, beta0 1.76, S1 4.49, beta1 2.42.
  const double psi0 = 0.8076;
  std::vector<double> delta, psi, sigma;
  for (int k = 1; k <= 60; ++k) {
    const double D = 0.006 * k;
    delta.push_back(D);
    psi.push_back(psi0 * (1 - 1.35 * std::pow(D, 1.80)) / (1 - D));
    sigma.push_back(D <= 0.28 ? 1.93 * std::pow(D, 1.76) : 4.49 * std::pow(D, 2.42));
  }
  const Eq13Fit f13 = fit_eq13(delta, psi, psi0);
  ASSERT_TRUE(f13.valid);
  EXPECT_NEAR(f13.alpha, 1.35, 1e-8);
  EXPECT_NEAR(f13.n, 1.80, 1e-8);
  EXPECT_NEAR(f13.r2, 1.0, 1e-12);
  const Eq14Fit fixed = fit_eq14(delta, sigma, 0.28);
  ASSERT_TRUE(fixed.valid);
  EXPECT_NEAR(fixed.S0, 1.93, 1e-9);
  EXPECT_NEAR(fixed.beta0, 1.76, 1e-10);
  EXPECT_NEAR(fixed.S1, 4.49, 1e-9);
  EXPECT_NEAR(fixed.beta1, 2.42, 1e-10);
  // The break found by search: the sample at 0.276 or 0.282 (the grid brackets 0.28).
  const Eq14Fit found = fit_eq14(delta, sigma);
  ASSERT_TRUE(found.valid);
  EXPECT_NEAR(found.delta_th, 0.28, 0.006);
  EXPECT_LT(found.rms_log, 1e-3);
  // Noise of 1% on psi: the fit still lands within a few percent.
  std::vector<double> noisy = psi;
  for (std::size_t k = 0; k < noisy.size(); ++k) noisy[k] *= 1 + 0.001 * std::sin(7.0 * k);
  const Eq13Fit fn = fit_eq13(delta, noisy, psi0);
  EXPECT_NEAR(fn.alpha / 1.35, 1.0, 0.05);
  EXPECT_NEAR(fn.n / 1.80, 1.0, 0.05);
}

TEST(Compaction, VoidPeakAndMarshallPermeability) {
  const VoidPeak p = void_peak({0.8, 0.85, 0.9, 0.95, 0.97}, {20, 26, 31, 24, 5});
  EXPECT_EQ(p.index, 2u);
  EXPECT_DOUBLE_EQ(p.psi_th, 0.9);
  EXPECT_DOUBLE_EQ(p.ratio, 31.0 / 20.0);
  // n equal voids of radius r in n classes: sum (2i - 1) = n^2, so K = phi^2 r^2 / 8.
  const double r = 1e-3, a = kPi * r * r;
  EXPECT_NEAR(marshall_permeability(std::vector<double>(12, a), 0.2, 12), 0.04 * r * r / 8, 1e-20);
  EXPECT_NEAR(marshall_permeability(std::vector<double>(12, a), 0.2, 4), 0.04 * r * r / 8, 1e-20);
  // Two sizes, two classes of equal area: K = phi^2 (r1^2 + 3 r2^2) / 32 with r1 the larger.
  const double r1 = 2e-3, r2 = 1e-3;
  std::vector<double> areas = {kPi * r1 * r1};
  for (int k = 0; k < 4; ++k) areas.push_back(kPi * r2 * r2);  // 4 small = 1 large in area
  EXPECT_NEAR(marshall_permeability(areas, 0.1, 2), 0.01 * (r1 * r1 + 3 * r2 * r2) / 32, 1e-20);
}
