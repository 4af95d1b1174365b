// `sculptbench render` and the demo's stereo frame, through the real executable.
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "render/image.h"
#include "tests/app/cli_runner.h"

namespace {

namespace fs = std::filesystem;
using sb::testing::fresh_dir;
using sb::testing::run_sculptbench;

struct Png {
  int width = 0;
  int height = 0;
  std::vector<unsigned char> rgba;
  int lit(int x0, int x1) const {
    int n = 0;
    for (int y = 0; y < height; ++y) {
      for (int x = x0; x < x1; ++x) {
        const unsigned char* p = &rgba[(static_cast<std::size_t>(y) * width + x) * 4];
        n += p[0] + p[1] + p[2] > 150 ? 1 : 0;
      }
    }
    return n;
  }
};

Png load(const fs::path& p) {
  Png png;
  try {
    const sb::render::Image img = sb::render::read_png(p);
    png.width = img.width;
    png.height = img.height;
    png.rgba = img.rgba;
  } catch (const std::invalid_argument&) {
    // an empty Png: the caller's expectations on its size fail
  }
  return png;
}

// A demo torus to render, written once per test folder by the demo itself.
fs::path demo_torus(const std::string& dir) {
  const auto r = run_sculptbench({"demo", "--out", dir});
  EXPECT_EQ(r.exit_code, 0) << r.err;
  return fs::path(dir) / "torus.obj";
}

TEST(RenderCli, WritesEachOutputModeAtTheRequestedSize) {
  const std::string dir = fresh_dir("render_cli_outputs");
  const fs::path mesh = demo_torus(dir);
  struct Case {
    const char* mode;
    int w;
    int h;
  };
  for (const Case c : {Case{"sbs", 2 * 96, 64}, Case{"tb", 96, 2 * 64}, Case{"anaglyph", 96, 64},
                       Case{"mono", 96, 64}}) {
    const fs::path out = fs::path(dir) / (std::string(c.mode) + ".png");
    const auto r = run_sculptbench({"render", mesh.string(), "--head", "0,0.2,0.6", "--size",
                                    "96x64", "--output", c.mode, "--out", out.string(),
                                    "--vk-validation"});
    ASSERT_EQ(r.exit_code, 0) << c.mode << ": " << r.err;
    const Png png = load(out);
    EXPECT_EQ(png.width, c.w) << c.mode;
    EXPECT_EQ(png.height, c.h) << c.mode;
    EXPECT_GT(png.lit(0, png.width), 50) << c.mode << ": the torus is visible";
  }
  const fs::path sep = fs::path(dir) / "eyes.png";
  const auto r = run_sculptbench({"render", mesh.string(), "--size", "96x64", "--output",
                                  "separate", "--shading", "zebra", "--out", sep.string(),
                                  "--setup", "hmd", "--head", "0,0.1,0.5", "--json"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("eyes_left.png"), std::string::npos) << r.out;
  EXPECT_EQ(load(fs::path(dir) / "eyes_left.png").width, 96);
  EXPECT_EQ(load(fs::path(dir) / "eyes_right.png").width, 96);
}

TEST(RenderCli, ModelOffsetMovesTheModelAcrossTheImage) {
  const std::string dir = fresh_dir("render_cli_offset");
  const fs::path mesh = demo_torus(dir);
  const fs::path out = fs::path(dir) / "left.png";
  // The demo torus sits at x = +0.16 m: shifted to x = -0.3 m it moves into the left half.
  const auto r = run_sculptbench({"render", mesh.string(), "--size", "128x80", "--output", "mono",
                                  "--model-offset", "-0.46,0,0", "--out", out.string()});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const Png png = load(out);
  EXPECT_GT(png.lit(0, 64), 50);
  EXPECT_EQ(png.lit(64, 128), 0);
}

// A model far from the head is drawn: the near and far planes a view file does not set follow
// the model (a 10 m far plane left the teddy's frame empty with exit code 0 from 20 m away); a
// view file's own far plane is kept and a warning says the model lies beyond it.
TEST(RenderCli, AModelFarFromTheHeadIsDrawn) {
  const std::string dir = fresh_dir("render_cli_far");
  const fs::path mesh = demo_torus(dir);
  for (const char* head : {"0,0,20", "0,0,100"}) {
    const fs::path out = fs::path(dir) / "far.png";
    const auto r = run_sculptbench({"render", mesh.string(), "--fit", "--head", head, "--size",
                                    "128x80", "--output", "mono", "--out", out.string()});
    ASSERT_EQ(r.exit_code, 0) << r.err;
    EXPECT_GT(load(out).lit(0, 128), 200) << head;
  }
  const fs::path view = fs::path(dir) / "view.json";
  std::ofstream(view) << R"({"format": "sculptbench-view", "version": 1, "far_m": 10})";
  const fs::path out = fs::path(dir) / "cut.png";
  const auto r = run_sculptbench({"render", mesh.string(), "--fit", "--head", "0,0,20", "--view",
                                  view.string(), "--size", "128x80", "--output", "mono", "--out",
                                  out.string()});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.err.find("outside the view's near and far planes"), std::string::npos) << r.err;
  EXPECT_EQ(load(out).lit(0, 128), 0);
}

// A camera behind the model sees it lit: the light is mirrored to the viewer's side (a monitor
// camera behind the torus saw an unlit silhouette); from the front nothing changes.
TEST(RenderCli, AModelSeenFromBehindIsLit) {
  const std::string dir = fresh_dir("render_cli_behind");
  const fs::path mesh = demo_torus(dir);
  std::vector<int> lit;
  for (const char* head : {"0,0.3,0.6", "0,-0.3,-0.6"}) {
    const fs::path out = fs::path(dir) / "view.png";
    const auto r =
        run_sculptbench({"render", mesh.string(), "--fit", "--setup", "monitor", "--head", head,
                         "--size", "128x80", "--output", "mono", "--out", out.string()});
    ASSERT_EQ(r.exit_code, 0) << r.err;
    lit.push_back(load(out).lit(0, 128));
  }
  EXPECT_GT(lit[0], 300);
  EXPECT_GT(lit[1], lit[0] / 2) << "from behind";
}

// --fit centres the model in double precision before its positions become floats, and OBJ
// coordinates are read in double: the torus a million metres from its origin renders as the one
// at the origin (it came out as a stepped cylinder).
TEST(RenderCli, FitDrawsAModelFarFromItsOriginAsAtTheOrigin) {
  const std::string dir = fresh_dir("render_cli_far_origin");
  const fs::path mesh = demo_torus(dir);
  std::ifstream in(mesh);
  std::ofstream shifted(fs::path(dir) / "shifted.obj");
  std::string line;
  while (std::getline(in, line)) {
    if (line.rfind("v ", 0) == 0) {
      std::istringstream v(line.substr(2));
      double x = 0.0;
      double y = 0.0;
      double z = 0.0;
      v >> x >> y >> z;
      char text[128];
      std::snprintf(text, sizeof text, "v %.10f %.10f %.10f", x + 1e6, y - 2e6, z + 5e5);
      shifted << text << "\n";
    } else if (line.rfind("vn ", 0) != 0) {
      shifted << line << "\n";
    }
  }
  shifted.close();
  std::ofstream plain(fs::path(dir) / "plain.obj");
  std::ifstream again(mesh);
  while (std::getline(again, line)) {
    if (line.rfind("vn ", 0) != 0) {
      plain << line << "\n";
    }
  }
  plain.close();
  std::vector<Png> images;
  for (const char* name : {"plain", "shifted"}) {
    const fs::path out = fs::path(dir) / (std::string(name) + ".png");
    const auto r =
        run_sculptbench({"render", (fs::path(dir) / (std::string(name) + ".obj")).string(), "--fit",
                         "--size", "160x120", "--output", "mono", "--out", out.string()});
    ASSERT_EQ(r.exit_code, 0) << r.err;
    images.push_back(load(out));
  }
  ASSERT_EQ(images[0].rgba.size(), images[1].rgba.size());
  std::size_t differing = 0;
  for (std::size_t i = 0; i < images[0].rgba.size(); i += 4) {
    differing += std::abs(images[0].rgba[i] - images[1].rgba[i]) > 8 ? 1 : 0;
  }
  EXPECT_LT(differing, images[0].rgba.size() / 4 / 200);  // under 0.5% of the pixels
  EXPECT_GT(images[1].lit(0, 160), 500);
}

TEST(RenderCli, ViewFileDescribesAHorizontalTable) {
  const std::string dir = fresh_dir("render_cli_view");
  const fs::path mesh = demo_torus(dir);
  const fs::path view = fs::path(dir) / "table.json";
  std::ofstream(view) << R"({"format": "sculptbench-view", "version": 1, "setup": "workbench",
    "head": {"position": [0.0, 0.5, 0.45]},
    "screen": {"lower_left": [-0.5, 0.0, 0.3], "lower_right": [0.5, 0.0, 0.3],
               "upper_left": [-0.5, 0.0, -0.3]}})";
  const fs::path out = fs::path(dir) / "table.png";
  const auto r = run_sculptbench({"render", mesh.string(), "--view", view.string(), "--size",
                                  "128x80", "--output", "anaglyph", "--out", out.string(),
                                  "--vk-validation"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_GT(load(out).lit(0, 128), 50);

  // The file's set-up is the one used when --setup is not given (it was ignored for the default
  // workbench: a monitor file rendered as no file at all, its fields never read).
  const fs::path monitor = fs::path(dir) / "monitor.json";
  std::ofstream(monitor) << R"({"format": "sculptbench-view", "version": 1, "setup": "monitor",
    "head": {"position": [0.0, 0.0, 0.9]},
    "monitor": {"target": [0, 0, 0], "vertical_fov_rad": 0.5, "convergence_m": 0.9}})";
  const auto render = [&](const std::vector<std::string>& extra, const fs::path& png) {
    std::vector<std::string> args = {"render", mesh.string(), "--size",
                                     "96x64",  "--out",       png.string()};
    args.insert(args.end(), extra.begin(), extra.end());
    const auto rr = run_sculptbench(args);
    EXPECT_EQ(rr.exit_code, 0) << rr.err;
    return load(png).rgba;
  };
  const auto from_file = render({"--view", monitor.string()}, fs::path(dir) / "m1.png");
  const auto from_both =
      render({"--view", monitor.string(), "--setup", "monitor"}, fs::path(dir) / "m2.png");
  const auto no_file = render({}, fs::path(dir) / "m3.png");
  ASSERT_FALSE(from_file.empty());
  EXPECT_EQ(from_file, from_both);
  EXPECT_NE(from_file, no_file);
  std::ofstream(monitor) << R"({"format": "sculptbench-view", "version": 1, "setup": "monitor",
    "monitor": {"target": [0, 0, 0], "up": [0, 0, 0]}})";
  const auto zero_up = run_sculptbench({"render", mesh.string(), "--view", monitor.string(),
                                        "--out", (fs::path(dir) / "m4.png").string()});
  EXPECT_EQ(zero_up.exit_code, 2) << zero_up.err;
  EXPECT_NE(zero_up.err.find("up"), std::string::npos) << zero_up.err;
}

TEST(RenderCli, BadArgumentsExitWithCodeTwoAndOneLineReason) {
  const std::string dir = fresh_dir("render_cli_bad");
  const fs::path mesh = demo_torus(dir);
  const fs::path out = fs::path(dir) / "x.png";
  const fs::path bad_view = fs::path(dir) / "bad.json";
  std::ofstream(bad_view) << R"({"format": "sculptbench-view", "version": 1,
    "screen": {"lower_left": [0, "a", 0]}})";
  struct Case {
    std::vector<std::string> args;
    const char* expect_in_err;
  };
  const std::vector<Case> cases = {
      {{"render", mesh.string(), "--out", out.string(), "--head", "1,2"}, "--head"},
      // A PNG under another format's name.
      {{"render", mesh.string(), "--out", (fs::path(dir) / "x.jpg").string()},
       "x.jpg: the image is written as PNG; expected a name ending in .png"},
      {{"render", mesh.string(), "--out", out.string(), "--size", "64by64"}, "--size"},
      {{"render", mesh.string(), "--out", out.string(), "--output", "interlaced"}, "--output"},
      {{"render", mesh.string(), "--out", out.string(), "--shading", "toon"}, "--shading"},
      {{"render", mesh.string(), "--out", out.string(), "--ipd", "-1"}, "--ipd"},
      {{"render", mesh.string(), "--out", out.string(), "--head", "0,0,-1"}, "head"},
      {{"render", mesh.string(), "--out", out.string(), "--model-scale", "0"}, "--model-scale"},
      {{"render", mesh.string(), "--out", out.string(), "--view", bad_view.string()},
       "screen.lower_left"},
      {{"render", mesh.string(), "--out", out.string(), "--gpu", "no-such-gpu"}, "rejected"},
      {{"render", (fs::path(dir) / "missing.obj").string(), "--out", out.string()}, "missing.obj"},
      {{"render", mesh.string()}, "--out"},
  };
  for (const auto& c : cases) {
    const auto r = run_sculptbench(c.args);
    EXPECT_EQ(r.exit_code, 2) << c.args.back() << ": " << r.err;
    EXPECT_NE(r.err.find(c.expect_in_err), std::string::npos) << r.err;
    EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
  }
  EXPECT_FALSE(fs::exists(out));
}

TEST(RenderCli, DemoWritesAStereoFrameOfItsModels) {
  const std::string dir = fresh_dir("render_cli_demo");
  const auto r = run_sculptbench({"--json", "demo", "--out", dir});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("stereo_sbs.png"), std::string::npos) << r.out;
  const Png sbs = load(fs::path(dir) / "stereo_sbs.png");
  EXPECT_EQ(sbs.width, 2 * sbs.height * 640 / 384);
  // Both models visible in both eyes.
  EXPECT_GT(sbs.lit(0, sbs.width / 2), 1000);
  EXPECT_GT(sbs.lit(sbs.width / 2, sbs.width), 1000);
  EXPECT_EQ(load(fs::path(dir) / "stereo_anaglyph.png").width, sbs.width / 2);
}

}  // namespace
