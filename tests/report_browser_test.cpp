// The report in a real browser: headless Chromium (Debian's chromium package; test.sh installs it
// when missing) opens the report of a small run, its self-check (the page's own script, run on
// load) lists the charts and pictures with a drawn, non-empty path and any script error, and
// the screenshot is not blank.
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <nlohmann/json.hpp>
#include <set>

#include "io/scenario.hpp"
#include "lab/runner.hpp"
#include "report/raster.hpp"
#include "helpers.hpp"
#include "lab_helpers.hpp"

using namespace grainlab;
namespace fs = std::filesystem;

namespace {

std::string find_chromium() {
  for (const char* name : {"chromium", "chromium-browser", "google-chrome"})
    if (std::system(fmt::format("command -v {} > /dev/null 2>&1", name).c_str()) == 0) return name;
  return "";
}

}  // namespace

TEST(ReportBrowser, HeadlessChromiumLoadsTheReportWithEveryChartDrawn) {
  const std::string chromium = find_chromium();
  if (chromium.empty())
    GTEST_SKIP() << "Chromium is not installed and could not be (test.sh installs Debian's chromium package: "
                    "apt-get install chromium); the browser check of report.html is skipped";
  const fs::path out = fs::temp_directory_path() / fmt::format("grainlab_browser_{}", ::getpid());
  fs::remove_all(out);
  test::run_small_ucs_with_report(out.string());
  const fs::path page = out / "report.html";
  ASSERT_TRUE(fs::exists(page));
  const fs::path profile = out / "chromium-profile", shot = out / "screenshot.png", dom = out / "dom.html", log = out / "chromium.log";
  const std::string flags = fmt::format(
      "--headless --no-sandbox --disable-gpu --no-first-run --disable-background-networking --disable-component-update "
      "--disable-sync --user-data-dir={} --window-size=1280,3000 --virtual-time-budget=5000",
      profile.string());
  ASSERT_EQ(std::system(fmt::format("timeout 180 {} {} --dump-dom file://{} > {} 2> {}", chromium, flags, page.string(), dom.string(),
                                    log.string())
                            .c_str()),
            0)
      << test::read_bytes(log);
  ASSERT_EQ(std::system(fmt::format("timeout 180 {} {} --screenshot={} file://{} >> {} 2>&1", chromium, flags, shot.string(),
                                    page.string(), log.string())
                            .c_str()),
            0)
      << test::read_bytes(log);

  // The self-check the page's script wrote on load.
  const std::string d = test::read_bytes(dom);
  const std::size_t a = d.find("<pre id=\"selfcheck\" hidden=\"\">");
  ASSERT_NE(a, std::string::npos) << "the page did not load: " << d.substr(0, 400) << test::read_bytes(log);
  const std::size_t b = d.find('>', a) + 1, e = d.find("</pre>", b);
  const nlohmann::json check = nlohmann::json::parse(d.substr(b, e - b));
  EXPECT_TRUE(check["errors"].empty()) << check.dump();
  EXPECT_TRUE(check["empty"].empty()) << "charts without a drawn curve: " << check["empty"].dump();
  std::set<std::string> ids;
  for (const auto& id : check["ids"]) ids.insert(id.get<std::string>());
  for (const char* id : {"deviator_stress", "strains", "confinement", "porosity", "cracks", "equilibrium", "specimen_initial", "specimen_final"})
    EXPECT_TRUE(ids.count(id)) << id << " missing; the page has " << check.dump();
  EXPECT_GE(check["charts"].get<int>(), 6);
  EXPECT_GE(check["pictures"].get<int>(), 2);

  // The screenshot: a real page, not a blank one.
  const Image img = decode_png(test::read_bytes(shot));
  EXPECT_GE(img.width, 800);
  std::size_t ink = 0;
  std::set<std::uint32_t> colours;
  for (int y = 0; y < img.height; ++y)
    for (int x = 0; x < img.width; ++x) {
      const std::uint8_t* p = img.at(x, y);
      if (p[0] < 240 || p[1] < 240 || p[2] < 240) ++ink;
      colours.insert((p[0] << 16) | (p[1] << 8) | p[2]);
    }
  const double fraction = static_cast<double>(ink) / (static_cast<double>(img.width) * img.height);
  EXPECT_GT(fraction, 0.02) << "screenshot nearly blank";
  EXPECT_GT(colours.size(), 50u);
  std::printf("browser check: %d charts, %d pictures, %.1f%% of the screenshot inked, %zu colours\n", check["charts"].get<int>(),
              check["pictures"].get<int>(), 100 * fraction, colours.size());
  fs::remove_all(out);
}
