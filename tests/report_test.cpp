// The report and its pictures: axes for awkward data, markers at the recorded values, PNG and
// VTU round trips, specimen pictures of known states (crack width = gap, slab sections), the
// notes of runs without cracks or stopped early, the sweep page, and the report of a real run.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cfloat>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <regex>
#include <set>

#include "analysis/voids.hpp"
#include "core/error.hpp"
#include "io/scenario.hpp"
#include "io/vtu.hpp"
#include "io/vtu_read.hpp"
#include "lab/runner.hpp"
#include "report/pictures.hpp"
#include "report/plot.hpp"
#include "report/raster.hpp"
#include "report/report.hpp"
#include "helpers.hpp"
#include "lab_helpers.hpp"

using namespace grainlab;
namespace fs = std::filesystem;

namespace {

void expect_axis_covers(const std::vector<double>& data, int target = 6) {
  const Axis a = nice_axis(data, target);
  ASSERT_FALSE(a.ticks.empty());
  EXPECT_LE(a.ticks.size(), static_cast<std::size_t>(2 * target + 3));
  EXPECT_TRUE(std::isfinite(a.lo) && std::isfinite(a.hi) && a.lo < a.hi);
  EXPECT_EQ(a.ticks.size(), a.labels.size());
  for (double v : data)
    if (std::isfinite(v) && std::abs(v) <= 1e307) {
      EXPECT_LE(a.lo, v);
      EXPECT_GE(a.hi, v);
    }
  for (std::size_t k = 1; k < a.ticks.size(); ++k) EXPECT_LT(a.ticks[k - 1], a.ticks[k]);
  // Neighbouring ticks never share a label.
  for (std::size_t k = 1; k < a.labels.size(); ++k) EXPECT_NE(a.labels[k - 1], a.labels[k]) << a.labels[k];
}

std::string slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

std::size_t count(const std::string& s, const std::string& what) {
  std::size_t n = 0;
  for (std::size_t p = 0; (p = s.find(what, p)) != std::string::npos; p += what.size()) ++n;
  return n;
}

}  // namespace

TEST(Plot, AxesCoverAwkwardDataWithDistinctTicks) {
  expect_axis_covers({0.0, 0.22e-3, 0.2e-3});
  expect_axis_covers({-5.0, -3.0, -4.5});                 // all negative
  expect_axis_covers({-2e-3, 7e5});                       // across zero, unequal magnitudes
  expect_axis_covers({1e6 + 0.1, 1e6 + 0.2, 1e6 + 0.3});  // a small spread on a large offset
  expect_axis_covers({1e-300, 3e-300});                   // near the smallest normal doubles
  expect_axis_covers({-1e300, 1e300});                    // a range of 2e300
  expect_axis_covers({-DBL_MAX, DBL_MAX});                // clamped to +-1e307, still finite
  expect_axis_covers({1e-9, 1e12});                       // 21 orders of magnitude
  expect_axis_covers({NAN, 2.0, INFINITY, 3.0});          // non-finite values are left out
  // Constant series get a range around the value; zero gets +-1.
  for (double c : {0.0, 7.0, -7.0, 3e-200}) {
    const Axis a = nice_axis({c, c, c});
    EXPECT_LT(a.lo, c);
    EXPECT_GT(a.hi, c);
    expect_axis_covers({c, c});
  }
  const Axis none = nice_axis({NAN, INFINITY});
  EXPECT_EQ(none.lo, 0.0);
  EXPECT_EQ(none.hi, 1.0);
  // The offset data: ticks 0.05 apart, labelled to the digit that differs.
  const Axis off = nice_axis({1e6 + 0.1, 1e6 + 0.3});
  EXPECT_DOUBLE_EQ(off.step, 0.05);
  EXPECT_EQ(off.labels[1], "1000000.1");
  EXPECT_EQ(tick_label(2.5e6, 5e5), "2.5e+06");
  EXPECT_EQ(tick_label(0.15, 0.05), "0.15");
}

TEST(Plot, ChartsPlaceMarkersAtTheirValuesAndLeaveGapsAtNonFinitePoints) {
  using F = ChartFrame;
  const std::vector<double> x = {0, 1, 2, 3, 4};
  const std::vector<double> y = {0, 10, NAN, 30, 20};
  const std::string svg = svg_line_chart("t", "x", x, {{"y", y}}, "y", {{3, 30, "peak"}}, "c1");
  // Axis 0..4 (ticks 1) and 0..30 (ticks 5): the marker at x = 3, y = 30.
  const double px = F::L + 3.0 / 4.0 * (F::W - F::L - F::R), py = F::T;
  EXPECT_NE(svg.find(fmt::format("cx=\"{:.1f}\" cy=\"{:.1f}\"", px, py)), std::string::npos) << svg;
  // The NaN splits the path in two pieces: two "M" moves.
  const std::size_t d = svg.find("class=\"series\" d=\"");
  ASSERT_NE(d, std::string::npos);
  const std::string path = svg.substr(d + 18, svg.find('"', d + 18) - d - 18);
  EXPECT_EQ(count(path, "M"), 2u) << path;
  EXPECT_EQ(count(path, "L"), 2u) << path;
  EXPECT_NE(svg.find("data-ax=\"0 4\""), std::string::npos);
  // A series without finite points is not drawn and not in the legend.
  const std::string two = svg_line_chart("t", "x", x, {{"a", y}, {"empty", {NAN, NAN, NAN, NAN, NAN}}}, "y");
  EXPECT_EQ(count(two, "class=\"series\""), 1u);
  EXPECT_EQ(two.find(">empty<"), std::string::npos);
  // Histogram: one bar per bin, heights by density.
  const std::string h = svg_histogram("pdf", "a", 0.0, 1.0, {1.0, 0.5, 0.0, 2.5}, "density", "h1");
  const std::size_t hd = h.find("class=\"series\" d=\"");
  ASSERT_NE(hd, std::string::npos);
  EXPECT_EQ(count(h.substr(hd, h.find("\"/>", hd) - hd), "Z"), 4u);
}

TEST(Plot, PngRoundTripAndBase64) {
  Image img;
  img.resize(7, 3);
  for (int y = 0; y < 3; ++y)
    for (int x = 0; x < 7; ++x) {
      img.at(x, y)[0] = static_cast<std::uint8_t>(30 * x);
      img.at(x, y)[1] = static_cast<std::uint8_t>(80 * y);
      img.at(x, y)[2] = static_cast<std::uint8_t>(x * y);
    }
  const std::string png = encode_png(img);
  EXPECT_EQ(png.substr(1, 3), "PNG");
  const Image back = decode_png(png);
  EXPECT_EQ(back.width, 7);
  EXPECT_EQ(back.height, 3);
  EXPECT_EQ(back.rgb, img.rgb);
  EXPECT_THROW(decode_png("not a png"), RunError);
  EXPECT_THROW(decode_png(png.substr(0, png.size() / 2)), RunError);
  EXPECT_EQ(base64("Man"), "TWFu");
  EXPECT_EQ(base64("Ma"), "TWE=");
  EXPECT_EQ(base64("M"), "TQ==");
  EXPECT_EQ(base64(""), "");
}

namespace {

// A 2D state: three grains in a row, 1 mm radius; the first two 0.5 mm apart (a crack between
// them), the third touching the second (bonded).
System three_grains() {
  System sys;
  sys.dim = 2;
  sys.box.dim = 2;
  sys.box.lo = Vec3(-10e-3, -10e-3, -0.5);
  sys.box.hi = Vec3(10e-3, 10e-3, 0.5);
  sys.particles.add(10, Vec3(0, 0, 0), 1e-3, 2650.0, 2);
  sys.particles.add(11, Vec3(2.5e-3, 0, 0), 1e-3, 2650.0, 2);
  sys.particles.add(12, Vec3(4.5e-3, 0, 0), 1e-3, 2650.0, 2);
  return sys;
}

}  // namespace

TEST(Pictures, VtuRoundTripAndCrackWidthIsTheGap) {
  const fs::path dir = fs::temp_directory_path() / fmt::format("grainlab_pictures_{}", ::getpid());
  fs::remove_all(dir);
  fs::create_directories(dir);
  const System sys = three_grains();
  const std::vector<std::string> files = write_snapshot(sys, dir.string(), 0);
  CrackShape crack{Vec3(1.25e-3, 0, 0), Vec3(1, 0, 0), 1e-3, 1, 0, 0.0, 10, 11};
  write_cracks_vtu((dir / "cracks_000000000.vtu").string(), 2, {crack});
  // Read back: positions, radii and ids as written.
  const VtuGrid g = read_vtu((dir / files[0]).string());
  ASSERT_EQ(g.num_points(), 3u);
  EXPECT_DOUBLE_EQ(g.points[3], 2.5e-3);
  ASSERT_NE(g.point("radius"), nullptr);
  EXPECT_DOUBLE_EQ(g.point("radius")->values[2], 1e-3);
  EXPECT_EQ(g.point("id")->values[1], 11.0);
  const VtuGrid c = read_vtu((dir / "cracks_000000000.vtu").string());
  ASSERT_EQ(c.num_cells(), 1u);
  EXPECT_EQ(c.cell("id1")->values[0], 10.0);
  EXPECT_EQ(c.cell("failure_mode")->values[0], 1.0);
  // A truncated file is refused naming it.
  const std::string text = slurp(dir / files[0]);
  std::ofstream(dir / "cut.vtu", std::ios::binary) << text.substr(0, text.size() - 40);
  try {
    read_vtu((dir / "cut.vtu").string());
    ADD_FAILURE() << "a truncated VTU was read";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("cut.vtu"), std::string::npos) << e.what();
  }
  EXPECT_THROW(read_vtu((dir / "missing.vtu").string()), InputError);

  SpecimenState s;
  s.dim = 2;
  s.particles = g;
  s.cracks = c;
  const PictureCounts n = picture_counts(s);
  EXPECT_EQ(n.grains, 3u);
  EXPECT_EQ(n.tensile, 1u);
  EXPECT_NEAR(n.max_gap, 0.5e-3, 1e-15);
  const Frame f = picture_frame({&s});
  // Extent -1 .. 5.5 mm across, widened by 4% of 6.5 mm each side.
  EXPECT_NEAR(f.u0, -1e-3 - 0.04 * 6.5e-3, 1e-12);
  EXPECT_NEAR(f.u1, 5.5e-3 + 0.04 * 6.5e-3, 1e-12);
  PictureOptions o;
  o.id = "p";
  o.color = GrainColor::CrackCount;
  const std::string svg = specimen_svg(s, f, o);
  EXPECT_EQ(count(svg, "<circle"), 3u);
  const double scale = 520.0 / (f.u1 - f.u0);
  // The crack: red, as wide as the gap (0.5 mm at the picture's scale).
  EXPECT_NE(svg.find(fmt::format("stroke=\"#d62728\" stroke-width=\"{:.2f}\"", 0.5e-3 * scale)), std::string::npos) << svg;
  // Colour by cracks: the two grains at the crack are coloured, the third stays grey.
  EXPECT_EQ(count(svg, "fill=\"#e4e4e4\""), 1u);
  fs::remove_all(dir);
}

TEST(Pictures, AThreeDimensionalSlabDrawsTheSectionsOfTheSpheresThePlaneCuts) {
  // Spheres of radius 1 mm at y = 0 (cut through their centres), y = 0.6 mm (section radius
  // 0.8 mm) and y = 1.5 mm (not cut); a fourth at y = -2 mm sets the extent so that the plane is
  // y = 0.
  VtuGrid p;
  p.points = {0, 0, 0, 3e-3, 0.6e-3, 0, 6e-3, 1.5e-3, 0, 9e-3, -2e-3, 5e-3};
  p.offsets = {1, 2, 3, 4};
  p.connectivity = {0, 1, 2, 3};
  p.types = {1, 1, 1, 1};
  p.point_data.push_back({"radius", 1, {1e-3, 1e-3, 1e-3, 1e-3}});
  p.point_data.push_back({"id", 1, {0, 1, 2, 3}});
  SpecimenState s;
  s.dim = 3;
  s.particles = p;
  const Frame f = picture_frame({&s});
  PictureOptions o;
  o.id = "slab";
  const std::string svg = specimen_svg(s, f, o);
  const double scale = 520.0 / (f.u1 - f.u0) < 1.4 * 520.0 / (f.v1 - f.v0) ? 520.0 / (f.u1 - f.u0) : 1.4 * 520.0 / (f.v1 - f.v0);
  // The plane: y midway between -2 and 1.5 mm = -0.25 mm. Sections: sqrt(1 - 0.25^2),
  // sqrt(1 - 0.85^2) mm; the sphere at 1.5 mm and the one at -2 mm are not cut.
  EXPECT_EQ(count(svg, "<circle"), 2u) << svg;
  EXPECT_NE(svg.find(fmt::format("r=\"{:.2f}\"", std::sqrt(1 - 0.25 * 0.25) * 1e-3 * scale)), std::string::npos) << svg;
  EXPECT_NE(svg.find(fmt::format("r=\"{:.2f}\"", std::sqrt(1 - 0.85 * 0.85) * 1e-3 * scale)), std::string::npos) << svg;
}

TEST(Report, RunsWithoutCracksOrStoppedEarlySaySo) {
  CsvTable h;
  h.header = {"step", "time", "phase", "axial_strain", "radial_strain", "volumetric_strain", "axial_stress", "radial_stress",
              "deviator_stress", "mean_stress", "ratio", "cracks_tensile", "cracks_shear"};
  for (int k = 0; k < 5; ++k)
    h.rows.push_back({100.0 * k, 1e-3 * k, NAN, 1e-4 * k, -2e-5 * k, 6e-5 * k, 1e6 * k, 0, 1e6 * k, 3e5 * k, 1e-3, 0, 0});
  nlohmann::json s = {{"model", "compression_test"}, {"scenario", "ucs"}, {"stop_reason", "max_strain"}, {"cracks_tensile", 0},
                      {"cracks_shear", 0}, {"peak_deviator_stress_Pa", 4e6}, {"young_modulus_Pa", 1e10}, {"poisson_ratio", 0.2}};
  std::vector<Figure> figs;
  const std::string html = render_report(s, h, "", "", &figs);
  EXPECT_NE(html.find("no cracks to show"), std::string::npos);
  EXPECT_NE(html.find("stopped at its strain limit before a post-peak drop"), std::string::npos);
  EXPECT_NE(html.find("10 GPa"), std::string::npos);  // E with its unit
  // The peak and the E fit range (25% and 50% of the peak: rows 1 and 2) are marked.
  EXPECT_NE(html.find("peak 4 MPa"), std::string::npos);
  EXPECT_NE(html.find("E fit from 25%"), std::string::npos);
  EXPECT_NE(html.find("nu fit from 25%"), std::string::npos);
  std::set<std::string> ids;
  for (const Figure& f : figs) ids.insert(f.id);
  for (const char* id : {"deviator_stress", "strains", "confinement", "cracks", "equilibrium"}) EXPECT_TRUE(ids.count(id)) << id;
  // A run with one history row has no curves, and says so.
  h.rows.resize(1);
  EXPECT_NE(render_report(s, h, "").find("fewer than two history rows"), std::string::npos);
  // A spring-network test stopped at its step limit.
  const nlohmann::json t = {{"model", "spring_network"}, {"stop_reason", "step_limit"}, {"bonds_broken", 0}};
  const std::string ht = render_report(t, h, "");
  EXPECT_NE(ht.find("stopped early, at its step limit"), std::string::npos);
  EXPECT_NE(ht.find("no cracks to show"), std::string::npos);
}

TEST(Report, SweepPageAveragesRealisationsAndLinksEveryCase) {
  nlohmann::json sw = {{"sweep", "s"}, {"scenario", "base.toml"}, {"ran", 8}, {"skipped_finished", 0}};
  for (const char* mode : {"\"TXC\"", "\"TXE\""})
    for (double p : {0.0, 0.1})
      for (int seed : {1, 2}) {
        const double peak = (std::string(mode) == "\"TXC\"" ? 1.0 : 0.8) * (0.5 + p) + 0.01 * seed;
        sw["cases"].push_back({{"case", fmt::format("c_{}_{}_{}", mode[1], p, seed)},
                               {"folder", fmt::format("c_{}_{}_{}", mode[1], p, seed)},
                               {"model", "spring_network"},
                               {"parameters", {{"triaxial.pressure", fmt::format("{}", p)}, {"triaxial.mode", mode}, {"triaxial.seed", std::to_string(seed)}}},
                               {"peak_shear_stress", peak},
                               {"yield_shear_stress", 0.5 * peak}});
      }
  sw["ratios"] = {{{"parameters", "triaxial.pressure=0 triaxial.seed=1 "}, {"peak_shear_stress_TXE_over_TXC", 0.8}}};
  std::vector<Figure> figs;
  const std::string html = render_sweep_report(sw, &figs);
  for (const auto& c : sw["cases"]) EXPECT_NE(html.find("href=\"" + c["folder"].get<std::string>() + "/report.html\""), std::string::npos);
  std::set<std::string> ids;
  for (const Figure& f : figs) ids.insert(f.id);
  EXPECT_TRUE(ids.count("sweep_peak_shear_stress"));
  EXPECT_TRUE(ids.count("sweep_yield_shear_stress"));
  EXPECT_TRUE(ids.count("sweep_txe_txc"));
  // Means over the two seeds (peaks differ by 0.01: sd 0.00707), one curve with its band per mode.
  const std::string& peak = std::find_if(figs.begin(), figs.end(), [](const Figure& f) { return f.id == "sweep_peak_shear_stress"; })->svg;
  EXPECT_NE(peak.find("mode TXC (mean)"), std::string::npos) << peak;
  EXPECT_NE(peak.find("mode TXE + 1 sd"), std::string::npos);
  EXPECT_EQ(count(peak, "class=\"series\""), 6u);
}

TEST(Report, ACompressionTestReportShowsItsCurvesAndSpecimenPictures) {
  const std::string out = (fs::temp_directory_path() / fmt::format("grainlab_report_ucs_{}", ::getpid())).string();
  fs::remove_all(out);
  const nlohmann::json s = test::run_small_ucs_with_report(out);
  ASSERT_GT(s["cracks_tensile"].get<int>() + s["cracks_shear"].get<int>(), 0) << s.dump(1);
  const std::string html = slurp(fs::path(out) / "report.html");
  for (const char* id : {"deviator_stress", "strains", "cracks", "specimen_initial", "specimen_final"}) {
    EXPECT_NE(html.find(fmt::format("id=\"{}\"", id)), std::string::npos) << id;
    EXPECT_TRUE(fs::exists(fs::path(out) / "figures" / (std::string(id) + ".svg"))) << id;
  }
  // The final picture draws every crack of the run (2D: one line per crack, red or blue).
  const std::string fin = slurp(fs::path(out) / "figures" / "specimen_final.svg");
  const std::size_t cracks = s["cracks_tensile"].get<std::size_t>() + s["cracks_shear"].get<std::size_t>();
  EXPECT_EQ(count(fin, "stroke=\"#d62728\"") + count(fin, "stroke=\"#1f77b4\""), cracks);
  EXPECT_NE(html.find(fmt::format("{} cracks at the end", cracks)), std::string::npos);
  EXPECT_EQ(html.find("<script src"), std::string::npos);  // self-contained
  EXPECT_EQ(html.find("http://") == std::string::npos || html.find("http://www.w3.org/2000/svg") != std::string::npos, true);
  // Regenerated by the command line, to the same page.
  std::string cli;
  ASSERT_EQ(test::run_cli(fmt::format("report {}", out), cli), 0) << cli;
  EXPECT_EQ(slurp(fs::path(out) / "report.html"), html);
  fs::remove_all(out);
}

namespace {

std::string unbase64(const std::string& in) {
  auto value = [](char c) -> int {
    if (c >= 'A' && c <= 'Z') return c - 'A';
    if (c >= 'a' && c <= 'z') return c - 'a' + 26;
    if (c >= '0' && c <= '9') return c - '0' + 52;
    return c == '+' ? 62 : c == '/' ? 63 : -1;
  };
  std::string out;
  unsigned acc = 0;
  int bits = 0;
  for (char c : in) {
    const int v = value(c);
    if (v < 0) break;
    acc = (acc << 6) | static_cast<unsigned>(v);
    bits += 6;
    if (bits >= 8) {
      bits -= 8;
      out += static_cast<char>((acc >> bits) & 0xff);
    }
  }
  return out;
}

}  // namespace

TEST(Pictures, LabelledVoidsGetOneColourEachAndTheGrainsStayGrey) {
  // A 6 x 6 square lattice of disks (r/s = 0.56): 36 closed voids, one per cell.
  const int m = 6;
  const double r = 1e-3, s = r / 0.56;
  std::vector<Vec3> centres;
  std::vector<Real> radii;
  for (int j = 0; j < m; ++j)
    for (int i = 0; i < m; ++i) {
      centres.emplace_back(i * s, j * s, 0);
      radii.push_back(r);
    }
  Box box;
  box.dim = 2;
  box.lo = Vec3::Zero();
  box.hi = Vec3(m * s, m * s, 1.0);
  box.periodic = {true, true, false};
  VoidOptions opt;
  opt.cell = s / 40;
  opt.keep_labels = true;
  const VoidStats st = analyze_voids(centres, radii, box, 2, opt);
  ASSERT_EQ(st.count(), 36u);
  ASSERT_EQ(st.labels.size(), static_cast<std::size_t>(st.n[0]) * st.n[1]);
  // The labels agree with the mask and with each void's cell count.
  const std::vector<std::uint8_t> solid = rasterise_grains(centres, radii, box, 2, st.n);
  std::vector<std::size_t> cells(st.count(), 0);
  for (std::size_t c = 0; c < solid.size(); ++c) {
    EXPECT_EQ(solid[c] != 0, st.labels[c] == VoidStats::kSolidCell);
    if (st.labels[c] >= 0) ++cells[static_cast<std::size_t>(st.labels[c])];
  }
  for (std::size_t v = 0; v < st.count(); ++v) EXPECT_EQ(cells[v], st.voids[v].cells);
  // The picture: the embedded PNG has the grid's size (240 x 240 cells) and 36 void colours
  // besides the grains' grey.
  const std::string svg = void_labels_svg(st, 2, "voids", "v");
  const std::string mark = "base64,";
  const std::size_t p = svg.find(mark);
  ASSERT_NE(p, std::string::npos);
  const Image img = decode_png(unbase64(svg.substr(p + mark.size(), svg.find('"', p) - p - mark.size())));
  EXPECT_EQ(img.width, st.n[0]);
  EXPECT_EQ(img.height, st.n[1]);
  std::set<std::uint32_t> colours;
  for (int y = 0; y < img.height; ++y)
    for (int x = 0; x < img.width; ++x) {
      const std::uint8_t* c = img.at(x, y);
      colours.insert((c[0] << 16) | (c[1] << 8) | c[2]);
    }
  EXPECT_EQ(colours.size(), 37u);
  EXPECT_TRUE(colours.count((205 << 16) | (205 << 8) | 205));
}

TEST(Report, ASoftGrainCompactionMarksThePeakAndThePsiThreshold) {
  // The history the compaction driver writes (docs/report.md): N_v / N_v^0 rises to 1.3 at
  // psi 0.9 and falls to 0; psi_th = 0.96.
  CsvTable h;
  h.header = {"step", "delta_bar", "sigma_bar", "psi", "N_v", "N_v_ratio", "A_v_fraction", "a_v", "grain_stress_variance"};
  for (int k = 0; k <= 20; ++k) {
    const double psi = 0.8 + 0.01 * k, r = psi <= 0.9 ? 1.0 + 3.0 * (psi - 0.8) : std::max(0.0, 1.3 - 13.0 * (psi - 0.9));
    h.rows.push_back({double(k), 0.01 * k, -0.02 * k * k, psi, 10 * r, r, 1 - psi, 1e-6, 1e-4 * k});
  }
  const nlohmann::json s = {{"model", "soft_grain_compaction"}, {"psi_th", 0.96}, {"void_peak_ratio", 1.3}};
  std::vector<Figure> figs;
  const std::string html = render_report(s, h, "", "", &figs);
  EXPECT_NE(html.find("peak N_v/N_v^0 = 1.3"), std::string::npos);
  EXPECT_NE(html.find("psi_th = 0.96"), std::string::npos);
  EXPECT_NE(html.find("threshold packing fraction psi_th"), std::string::npos);
  std::set<std::string> ids;
  for (const Figure& f : figs) ids.insert(f.id);
  for (const char* id : {"void_count", "compaction_stress", "compaction_psi", "void_area", "grain_stress_variance"}) EXPECT_TRUE(ids.count(id)) << id;
  // The peak marker sits at psi = 0.9 on an axis 0.8 .. 1.0 (ticks 0.05): half way across.
  using F = ChartFrame;
  const std::string& vc = std::find_if(figs.begin(), figs.end(), [](const Figure& f) { return f.id == "void_count"; })->svg;
  EXPECT_NE(vc.find(fmt::format("cx=\"{:.1f}\"", F::L + 0.5 * (F::W - F::L - F::R))), std::string::npos) << vc;
}
