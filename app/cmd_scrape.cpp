// `sculptbench scrape IN OUT --pass A;B ...`: the clay tools of modeling/scraping/ from the command
// line, chosen by --tool:
//   rake   (default) scrapes IN along straight passes, writes the result and reports, per pass,
//          the material removed and the cutting force the hands would feel at mid-pass
//          (simplified model k_p A, split by the lever rule);
//   sand   strokes a sanding pad (--pad-radius, pressed along -up with --force newtons) along
//          each pass, writes the result and reports, per pass, the volume removed, the
//          roughness change under the stroke and the pad's force at mid-stroke (normal and
//          friction at --speed);
//   sweep  sweeps --profile along the trajectory of the one --pass "P0;P1;...;Pn" with --rule,
//          the profile's y axis starting along --up and its plane across the first segment;
//          writes the swept surface alone to OUT (IN gives the surface of --rule surface, whose
//          normals are its closest faces').
// Errors name the option, the value and what was expected, and exit with code 2.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <functional>
#include <iostream>
#include <memory>
#include <sstream>

#include <nlohmann/json.hpp>

#include "app/cli_checks.h"
#include "app/command.h"
#include "modeling/flow/curvature.h"
#include "modeling/flow/mutation.h"
#include "modeling/mesh/mesh_info.h"
#include "modeling/mesh/mesh_io.h"
#include "modeling/scraping/cutting_force.h"
#include "modeling/scraping/height_patch.h"
#include "modeling/scraping/rake.h"
#include "modeling/scraping/removal.h"
#include "modeling/scraping/sanding.h"
#include "modeling/scraping/sweep.h"
#include "modeling/shown.h"

namespace sb::app {
namespace {

namespace sc = modeling::scraping;
using V3 = Eigen::Vector3d;

V3 parse_point(const std::string& option, const std::string& text) {
  std::stringstream ss(text);
  std::string item;
  std::vector<double> v;
  while (std::getline(ss, item, ',')) {
    try {
      std::size_t used = 0;
      const double x = std::stod(item, &used);
      if (used != item.size() || !std::isfinite(x))
        throw std::invalid_argument(item);
      v.push_back(x);
    } catch (const std::exception&) {
      throw UsageError("scrape " + option + " '" + text + "': expected X,Y,Z");
    }
  }
  if (v.size() != 3) {
    throw UsageError("scrape " + option + " '" + text + "': expected X,Y,Z");
  }
  return {v[0], v[1], v[2]};
}

// The blade at p moving toward `toward`, its plate rising along up: x along the edge, y up the
// blade, z toward the cut.
Eigen::Isometry3d blade_pose(const V3& p, const V3& direction, const V3& up) {
  const V3 y = up.normalized();
  const V3 z = (direction - direction.dot(y) * y).normalized();
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear().col(0) = y.cross(z);
  T.linear().col(1) = y;
  T.linear().col(2) = z;
  T.translation() = p;
  return T;
}

struct Options {
  std::string in, out, tool = "rake", rake_file, up = "0,1,0", clay = "medium_oil_clay";
  std::vector<std::string> passes;
  double width_m = 0.04, sagitta_m = 0.0, max_edge_m = 0.0, speed_m_per_s = 0.05;
  // sand
  double pad_radius_m = 0.02, force_n = 10.0;
  // sweep
  std::string profile = "circle:0.01", rule = "enhanced_frenet", axis = "0,1,0",
              plane_normal = "0,1,0";
  bool closed = false, no_caps = false;
};

void require_finite(bool ok, const std::string& option, double value, const std::string& expected) {
  if (!ok) {
    throw UsageError("scrape " + option + " " + modeling::shown(value) + ": expected " + expected);
  }
}

V3 parse_direction(const std::string& option, const std::string& text) {
  const V3 d = parse_point(option, text);
  if (!(d.norm() > 0.0)) {
    throw UsageError("scrape " + option + " '" + text + "': expected a non-zero direction");
  }
  return d.normalized();
}

// The pad at p, pressed along -up, x along the stroke.
Eigen::Isometry3d pad_pose(const V3& p, const V3& direction, const V3& up) {
  const V3 z = up.normalized();
  const V3 x = (direction - direction.dot(z) * z).normalized();
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear().col(0) = x;
  T.linear().col(1) = z.cross(x);
  T.linear().col(2) = z;
  T.translation() = p;
  return T;
}

// RMS over the vertices within r of the segment ab of their offset from their neighbours' mean
// along the vertex normal (the umbrella's normal part): the surface's small-scale roughness.
double roughness_near(const modeling::TriMesh& mesh, const V3& a, const V3& b, double r) {
  double sum2 = 0.0;
  std::size_t n = 0;
  const V3 ab = b - a;
  for (auto v : mesh.vertices()) {
    const V3 p = modeling::to_eigen(mesh.point(v));
    const double s = std::clamp((p - a).dot(ab) / std::max(ab.squaredNorm(), 1e-300), 0.0, 1.0);
    if ((p - (a + s * ab)).norm() > r || mesh.is_boundary(v))
      continue;
    V3 mean = V3::Zero();
    int k = 0;
    for (auto w : mesh.vv_range(v)) {
      mean += modeling::to_eigen(mesh.point(w));
      ++k;
    }
    if (k == 0)
      continue;
    const V3 normal = modeling::flow::vertex_normal(mesh, v);
    const double d = (p - mean / k).dot(normal);
    sum2 += d * d;
    ++n;
  }
  return n == 0 ? 0.0 : std::sqrt(sum2 / static_cast<double>(n));
}

// --max-edge against the clay's own edges: far finer would refine the cut region to millions of
// faces (about (mean / max-edge)^2 times as many there) before anything is seen.
constexpr double kMaxRefinement = 20.0;
void check_max_edge(const Options& o, double mean_edge) {
  if (o.max_edge_m > 0.0 && o.max_edge_m * kMaxRefinement < mean_edge) {
    char what[200];
    std::snprintf(what, sizeof what,
                  "scrape --max-edge %g: expected at least 1/%g of the clay's mean edge (%g m)",
                  o.max_edge_m, kMaxRefinement, mean_edge);
    throw UsageError(what);
  }
}

constexpr double kMaxPassCoordinateM = 1e6;

std::vector<std::pair<V3, V3>> parse_passes(const Options& o, const V3& up, const char* across) {
  std::vector<std::pair<V3, V3>> passes;
  for (const auto& p : o.passes) {
    const auto semi = p.find(';');
    if (semi == std::string::npos) {
      throw UsageError("scrape --pass '" + p + "': expected \"AX,AY,AZ;BX,BY,BZ\"");
    }
    const V3 a = parse_point("--pass", p.substr(0, semi));
    const V3 b = parse_point("--pass", p.substr(semi + 1));
    // (A pass's length must fit the scraper's sub-steps, which its check finds; points so far out
    // that the length overflows to infinity slipped past that check as a pass of no steps.)
    if (!(std::max(a.cwiseAbs().maxCoeff(), b.cwiseAbs().maxCoeff()) <= kMaxPassCoordinateM)) {
      throw UsageError("scrape --pass '" + p + "': expected coordinates within +-1e6 m");
    }
    const V3 d = b - a;
    if ((d - d.dot(up.normalized()) * up.normalized()).norm() < 1e-9) {
      throw UsageError("scrape --pass '" + p + "': the pass must move across the " + across +
                       " (not along --up)");
    }
    passes.emplace_back(a, b);
  }
  return passes;
}

nlohmann::json mesh_summary(const modeling::MeshInfo& info) {
  return {{"vertices", info.vertices},
          {"faces", info.faces},
          {"closed", info.closed},
          {"manifold", info.manifold},
          {"boundary_loops", info.boundary_loops},
          {"degenerate_faces", info.degenerate_faces},
          {"folded_edges", info.folded_edges},
          {"volume_m3", info.volume ? nlohmann::json(*info.volume) : nlohmann::json()}};
}

int run_rake(const Options& o, CommandContext ctx) {
  sc::Rake rake;
  try {
    if (!o.rake_file.empty()) {
      rake = sc::load_rake(o.rake_file);
    } else {
      rake.profile = o.sagitta_m > 0.0 ? sc::RakeProfile::arc(o.width_m, o.sagitta_m)
                                       : sc::RakeProfile::straight(o.width_m);
    }
    sc::validate(rake);
  } catch (const std::invalid_argument& e) {
    throw UsageError(std::string("scrape: ") + e.what());
  }
  const sc::ClayMaterial* clay = sc::find_clay(o.clay);
  if (clay == nullptr) {
    std::string names;
    for (const auto& c : sc::clay_presets())
      names += (names.empty() ? "" : ", ") + std::string(c.name);
    throw UsageError("scrape --clay '" + o.clay + "': expected one of " + names);
  }
  if (!(o.speed_m_per_s > 0.0)) {
    throw UsageError("scrape --speed: expected a value > 0");
  }
  const V3 up = parse_point("--up", o.up);
  if (!(up.norm() > 0.0))
    throw UsageError("scrape --up: expected a non-zero direction");
  const auto passes = parse_passes(o, up, "blade");

  modeling::TriMesh mesh = modeling::read_mesh(o.in);
  const double mean_edge = modeling::mean_edge_length(mesh);
  check_max_edge(o, mean_edge);
  sc::RemovalParams rp;
  rp.max_edge_m = o.max_edge_m > 0.0 ? o.max_edge_m : std::max(1e-4, 0.6 * mean_edge);
  rp.min_edge_m = 0.4 * rp.max_edge_m;
  rp.max_substep_m = 0.5 * rp.max_edge_m;
  try {
    sc::validate(rp);
  } catch (const std::invalid_argument& e) {
    throw UsageError(std::string("scrape --max-edge: ") + e.what());
  }
  sc::ForceParams fp;
  fp.material = *clay;

  modeling::flow::MeshEditor editor(mesh);
  nlohmann::json report = nlohmann::json::array();
  double volume = modeling::compute_mesh_info(mesh).volume.value_or(0.0);
  for (std::size_t i = 0; i < passes.size(); ++i) {
    const auto& [a, b] = passes[i];
    const Eigen::Isometry3d Ta = blade_pose(a, b - a, up);
    const Eigen::Isometry3d Tb = blade_pose(b, b - a, up);
    // The force at mid-pass, against the clay as it is before this pass reaches there.
    const Eigen::Isometry3d Tm = blade_pose(0.5 * (a + b), b - a, up);
    sc::PatchExtent extent;
    const double half = 0.5 * rake.width_m() + 4.0 * rp.max_edge_m;
    extent.x_min_m = -half;
    extent.x_max_m = half;
    extent.z_min_m = -0.02;
    extent.z_max_m = 0.02;
    extent.y_min_m = -0.2;
    extent.y_max_m = 0.2;
    extent.cell_m = std::max(2e-4, rp.max_edge_m / 2.0);
    const sc::HeightPatch patch = sc::build_height_patch(editor, Tm, extent, 4.0 * rp.max_edge_m);
    const V3 velocity = o.speed_m_per_s * (b - a).normalized();
    const sc::RakeForce force = sc::rake_force(patch, rake, fp, Tm, velocity);

    editor.begin_change("scrape");
    sc::RemovalReport r;
    try {
      r = sc::remove_material(editor, rake, Ta, Tb, rp);
    } catch (const std::invalid_argument& e) {
      throw UsageError("scrape --pass " + o.passes[i] + ": " + e.what());
    }
    editor.commit_change();
    const double after = modeling::compute_mesh_info(mesh).volume.value_or(0.0);
    report.push_back({{"pass", i},
                      {"removed_m3", volume - after},
                      {"swept", r.swept},
                      {"moved_vertices", r.moved},
                      {"chip_area_m2", force.section.chip_area_m2},
                      {"force_n", force.total_n.norm()},
                      {"left_hand_n", force.hands.left_n.norm()},
                      {"right_hand_n", force.hands.right_n.norm()},
                      {"degenerate_faces_left", r.degenerate_left}});
    volume = after;
  }
  editor.collect_garbage();
  mesh.update_normals();
  const auto info = modeling::compute_mesh_info(mesh);
  modeling::write_mesh(mesh, o.out);
  if (ctx.global->json) {
    std::cout << nlohmann::json{{"in", o.in},
                                {"out", o.out},
                                {"passes", report},
                                {"vertices", info.vertices},
                                {"faces", info.faces},
                                {"closed", info.closed},
                                {"manifold", info.manifold},
                                // The result's, as mesh-info counts them (each pass's
                                // degenerate_faces_left: those it touched and could not repair).
                                {"degenerate_faces", info.degenerate_faces},
                                {"folded_edges", info.folded_edges},
                                {"volume_m3",
                                 info.volume ? nlohmann::json(*info.volume) : nlohmann::json()}}
                     .dump(2)
              << "\n";
  } else {
    std::cout << o.in << " -> " << o.out << ": " << passes.size() << " passes, " << info.faces
              << " faces" << (info.manifold ? "" : " (not manifold)") << "\n";
    for (const auto& p : report) {
      std::cout << "  pass " << p["pass"].get<int>() << ": removed "
                << p["removed_m3"].get<double>() * 1e6 << " cm^3, force at mid-pass "
                << p["force_n"].get<double>() << " N (left " << p["left_hand_n"].get<double>()
                << ", right " << p["right_hand_n"].get<double>() << ")\n";
    }
  }
  return 0;
}

int run_sand(const Options& o, CommandContext ctx) {
  require_finite(std::isfinite(o.force_n) && o.force_n >= 0.0, "--force", o.force_n,
                 "a force >= 0 (N)");
  require_finite(std::isfinite(o.pad_radius_m) && o.pad_radius_m > 0.0, "--pad-radius",
                 o.pad_radius_m, "a radius > 0 (m)");
  require_finite(std::isfinite(o.speed_m_per_s) && o.speed_m_per_s > 0.0, "--speed",
                 o.speed_m_per_s, "a speed > 0 (m/s)");
  const V3 up = parse_direction("--up", o.up);
  const auto passes = parse_passes(o, up, "pad");
  const sc::SandingPad pad{o.pad_radius_m};

  modeling::TriMesh mesh = modeling::read_mesh(o.in);
  check_max_edge(o, modeling::mean_edge_length(mesh));
  sc::SandingParams sp;
  sp.max_edge_m = o.max_edge_m > 0.0 ? o.max_edge_m : std::max(1e-4, 1.5 * modeling::mean_edge_length(mesh));
  sp.min_edge_m = 0.4 * sp.max_edge_m;
  sp.max_substep_m = std::min(sp.max_substep_m, 0.1 * pad.radius_m);
  try {
    sc::validate(sp);
  } catch (const std::invalid_argument& e) {
    throw UsageError(std::string("scrape --max-edge: ") + e.what());
  }
  modeling::flow::MeshEditor editor(mesh);
  nlohmann::json report = nlohmann::json::array();
  double volume = modeling::compute_mesh_info(mesh).volume.value_or(0.0);
  for (std::size_t i = 0; i < passes.size(); ++i) {
    const auto& [a, b] = passes[i];
    const Eigen::Isometry3d Tm = pad_pose(0.5 * (a + b), b - a, up);
    const sc::SandingSnapshot snapshot = sc::build_sanding_snapshot(editor, pad, Tm, 0.0);
    const sc::SandingForce force = sc::sanding_force(snapshot, pad, sc::SandingForceParams{}, Tm,
                                                     o.speed_m_per_s * (b - a).normalized());
    const double rough_before = roughness_near(mesh, a, b, 0.5 * pad.radius_m);
    editor.begin_change("sand");
    const sc::SandingReport r =
        sc::sand(editor, pad, pad_pose(a, b - a, up), pad_pose(b, b - a, up), o.force_n, sp);
    editor.commit_change();
    const double after = modeling::compute_mesh_info(mesh).volume.value_or(0.0);
    report.push_back(
        {{"pass", i},
         {"removed_m3", volume - after},
         {"moved_vertices", r.moved},
         {"max_displacement_m", r.max_displacement_m},
         {"roughness_before_m", rough_before},
         {"roughness_after_m", roughness_near(mesh, a, b, 0.5 * pad.radius_m)},
         {"in_contact", force.in_contact},
         {"normal_force_n", force.normal_n.norm()},
         {"friction_n", force.friction_n.norm()},
         {"contact_normal",
          {force.contact_normal.x(), force.contact_normal.y(), force.contact_normal.z()}}});
    volume = after;
  }
  editor.collect_garbage();
  mesh.update_normals();
  const auto info = modeling::compute_mesh_info(mesh);
  modeling::write_mesh(mesh, o.out);
  if (ctx.global->json) {
    nlohmann::json j = mesh_summary(info);
    j["tool"] = "sand";
    j["in"] = o.in;
    j["out"] = o.out;
    j["passes"] = report;
    std::cout << j.dump(2) << "\n";
  } else {
    std::cout << o.in << " -> " << o.out << ": " << passes.size() << " sanding strokes, "
              << info.faces << " faces" << (info.manifold ? "" : " (not manifold)") << "\n";
    for (const auto& p : report) {
      std::cout << "  stroke " << p["pass"].get<int>() << ": removed "
                << p["removed_m3"].get<double>() * 1e6 << " cm^3, roughness "
                << p["roughness_before_m"].get<double>() * 1e6 << " -> "
                << p["roughness_after_m"].get<double>() * 1e6 << " um, pad force "
                << p["normal_force_n"].get<double>() << " N (friction "
                << p["friction_n"].get<double>() << " N)\n";
    }
  }
  return 0;
}

sc::SweepProfile parse_profile(const std::string& text, bool closed) {
  const std::string expected =
      "expected circle:RADIUS[:SEGMENTS] or a polyline \"A,B;A,B;...\" (m)";
  sc::SweepProfile profile;
  if (text.rfind("circle:", 0) == 0) {
    std::stringstream ss(text.substr(7));
    std::string radius, segments = "48";
    std::getline(ss, radius, ':');
    std::getline(ss, segments, ':');
    try {
      std::size_t used_r = 0, used_s = 0;
      const double r = std::stod(radius, &used_r);
      const int n = std::stoi(segments, &used_s);
      if (used_r != radius.size() || used_s != segments.size())
        throw std::invalid_argument(text);
      return sc::circle_profile(r, n);
    } catch (const UsageError&) {
      throw;
    } catch (const std::invalid_argument& e) {
      const std::string why = e.what();
      throw UsageError("scrape --profile '" + text +
                       "': " + (why.rfind("sweep", 0) == 0 ? why : expected));
    } catch (const std::exception&) {
      throw UsageError("scrape --profile '" + text + "': " + expected);
    }
  }
  std::stringstream ss(text);
  std::string item;
  while (std::getline(ss, item, ';')) {
    std::stringstream xs(item);
    std::string a, b, extra;
    std::getline(xs, a, ',');
    std::getline(xs, b, ',');
    try {
      std::size_t ua = 0, ub = 0;
      const double x = std::stod(a, &ua), y = std::stod(b, &ub);
      if (ua != a.size() || ub != b.size() || std::getline(xs, extra, ',')) {
        throw std::invalid_argument(item);
      }
      profile.points_m.emplace_back(x, y);
    } catch (const std::exception&) {
      throw UsageError("scrape --profile '" + text + "': point '" + item + "': " + expected);
    }
  }
  profile.closed = closed;
  return profile;
}

int run_sweep(const Options& o, CommandContext ctx) {
  if (o.passes.size() != 1) {
    throw UsageError("scrape --tool sweep --pass: " + std::to_string(o.passes.size()) +
                     " given, expected one trajectory \"X,Y,Z;X,Y,Z;...\"");
  }
  std::vector<V3> points;
  {
    std::stringstream ss(o.passes[0]);
    std::string item;
    while (std::getline(ss, item, ';'))
      points.push_back(parse_point("--pass", item));
  }
  if (points.size() < 2) {
    throw UsageError("scrape --pass '" + o.passes[0] +
                     "': expected a trajectory of at least 2 points \"X,Y,Z;X,Y,Z;...\"");
  }
  sc::SweepParams params;
  if (!sc::parse_sweep_rule(o.rule, params.rule)) {
    throw UsageError("scrape --rule '" + o.rule +
                     "': expected constant, constant_axis, frenet, enhanced_frenet, along_plane "
                     "or surface");
  }
  const sc::SweepProfile profile = parse_profile(o.profile, o.closed);
  const V3 up = parse_direction("--up", o.up);
  params.axis = parse_direction("--axis", o.axis);
  params.plane_normal = parse_direction("--plane-normal", o.plane_normal);
  params.cap_ends = !o.no_caps;
  const V3 first = points[1] - points[0];
  if ((first - first.dot(up) * up).norm() < 1e-12) {
    throw UsageError("scrape --pass '" + o.passes[0] +
                     "': the first segment runs along --up, expected it across the profile");
  }
  modeling::TriMesh surface;
  if (params.rule == sc::SweepRule::kSurfaceBased) {
    surface = modeling::read_mesh(o.in);
    params.surface_normal = sc::mesh_surface_normal(surface);
  }
  // The profile's y along up, its plane across the first segment (the blade frame's convention).
  const Eigen::Matrix3d R0 = blade_pose(points[0], first, up).linear();
  std::vector<Eigen::Isometry3d> poses;
  for (const V3& p : points) {
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    T.linear() = R0;
    T.translation() = p;
    poses.push_back(T);
  }
  modeling::TriMesh mesh;
  try {
    mesh = sc::sweep_profile(profile, poses, params);
  } catch (const std::invalid_argument& e) {
    throw UsageError(std::string("scrape --tool sweep: ") + e.what());
  }
  const auto info = modeling::compute_mesh_info(mesh);
  modeling::write_mesh(mesh, o.out);
  if (ctx.global->json) {
    nlohmann::json j = mesh_summary(info);
    j["tool"] = "sweep";
    j["rule"] = sc::to_string(params.rule);
    j["out"] = o.out;
    j["area_m2"] = info.area;
    std::cout << j.dump(2) << "\n";
  } else {
    std::cout << "sweep (" << sc::to_string(params.rule) << ") -> " << o.out << ": " << info.faces
              << " faces, " << (info.closed ? "closed" : "open")
              << (info.manifold ? "" : " (not manifold)") << ", area " << info.area * 1e4
              << " cm^2\n";
  }
  return 0;
}
}  // namespace

void add_scrape_command(CLI::App& app, CommandContext ctx) {
  auto* sub = app.add_subcommand(
      "scrape",
      "Scrape a mesh with a rake, sand it, or sweep a profile (clay modelling, seed 000)");
  auto o = std::make_shared<Options>();
  sub->add_option("IN", o->in, "Input mesh (the clay; sweep: the surface of --rule surface)")
      ->required();
  sub->add_option("OUT", o->out, "Output mesh (written atomically)")->required();
  sub->add_option("--pass", o->passes,
                  "A pass of the edge's (pad's) centre from A to B: \"AX,AY,AZ;BX,BY,BZ\" "
                  "(repeatable); sweep: one trajectory \"X,Y,Z;X,Y,Z;...\"")
      ->required();
  sub->add_option("--rake", o->rake_file, "Rake template file (sculptbench.rake JSON)");
  sub->add_option("--width", o->width_m, "Straight or arc blade width (m)")
      ->check(finite_range(1e-4, 10.0))
      ->capture_default_str();
  sub->add_option("--sagitta", o->sagitta_m, "Arc blade: depth of the curve (m); 0: straight")
      ->check(finite_non_negative())
      ->capture_default_str();
  sub->add_option("--up", o->up, "Direction the blade plate rises (X,Y,Z)")->capture_default_str();
  sub->add_option("--max-edge", o->max_edge_m,
                  "Resolution kept near the cut (m; default 0.6 mean edge)")
      ->check(finite_positive());
  sub->add_option("--clay", o->clay, "Clay preset for the force report")->capture_default_str();
  sub->add_option("--speed", o->speed_m_per_s, "Cutting (sliding) speed for the force report (m/s)")
      ->capture_default_str();
  sub->add_option("--tool", o->tool, "rake, sand or sweep")->capture_default_str();
  sub->add_option("--pad-radius", o->pad_radius_m, "sand: the pad's radius (m)")
      ->capture_default_str();
  sub->add_option("--force", o->force_n, "sand: the force pressing the pad (N)")
      ->capture_default_str();
  sub->add_option("--profile", o->profile,
                  "sweep: circle:RADIUS[:SEGMENTS] or a polyline \"A,B;A,B;...\" (m)")
      ->capture_default_str();
  sub->add_flag("--closed", o->closed, "sweep: the polyline profile is closed");
  sub->add_flag("--no-caps", o->no_caps, "sweep: leave a closed profile's ends open");
  sub->add_option("--rule", o->rule,
                  "sweep: constant, constant_axis, frenet, enhanced_frenet, along_plane, surface")
      ->capture_default_str();
  sub->add_option("--axis", o->axis, "sweep, constant_axis: the fixed axis (X,Y,Z)")
      ->capture_default_str();
  sub->add_option("--plane-normal", o->plane_normal, "sweep, along_plane: the plane's normal")
      ->capture_default_str();
  on_chosen(sub, ctx, [ctx, o]() {
    require_output_path("OUT", o->out);
    if (o->tool == "rake")
      return run_rake(*o, ctx);
    if (o->tool == "sand")
      return run_sand(*o, ctx);
    if (o->tool == "sweep")
      return run_sweep(*o, ctx);
    throw UsageError("scrape --tool '" + o->tool + "': expected rake, sand or sweep");
  });
}

}  // namespace sb::app
