// `sculptbench scrape IN OUT --pass A;B ...`: scrapes a mesh with a rake along straight passes
// (modeling/scraping/), writes the result and reports, per pass, the material removed and the
// cutting force the hands would feel at mid-pass (simplified model k_p A, split by the lever rule).
#include <cmath>
#include <iostream>
#include <memory>
#include <nlohmann/json.hpp>
#include <sstream>

#include "app/command.h"
#include "modeling/flow/mutation.h"
#include "modeling/mesh/mesh_info.h"
#include "modeling/mesh/mesh_io.h"
#include "modeling/scraping/cutting_force.h"
#include "modeling/scraping/height_patch.h"
#include "modeling/scraping/rake.h"
#include "modeling/scraping/removal.h"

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
      if (used != item.size() || !std::isfinite(x)) throw std::invalid_argument(item);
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

}  // namespace

void add_scrape_command(CLI::App& app, CommandContext ctx) {
  auto* sub = app.add_subcommand(
      "scrape", "Scrape a mesh with a rake along straight passes (clay modelling, seed 000)");
  struct Options {
    std::string in, out, rake_file, up = "0,1,0", clay = "medium_oil_clay";
    std::vector<std::string> passes;
    double width_m = 0.04, sagitta_m = 0.0, max_edge_m = 0.0, speed_m_per_s = 0.05;
  };
  auto o = std::make_shared<Options>();
  sub->add_option("IN", o->in, "Input mesh (the clay)")->required();
  sub->add_option("OUT", o->out, "Output mesh (written atomically)")->required();
  sub->add_option("--pass", o->passes,
                  "A pass of the edge's centre from A to B: \"AX,AY,AZ;BX,BY,BZ\" (repeatable)")
      ->required();
  sub->add_option("--rake", o->rake_file, "Rake template file (sculptbench.rake JSON)");
  sub->add_option("--width", o->width_m, "Straight or arc blade width (m)")->capture_default_str();
  sub->add_option("--sagitta", o->sagitta_m, "Arc blade: depth of the curve (m); 0: straight")
      ->capture_default_str();
  sub->add_option("--up", o->up, "Direction the blade plate rises (X,Y,Z)")->capture_default_str();
  sub->add_option("--max-edge", o->max_edge_m, "Resolution kept near the cut (m; default 0.6 mean edge)");
  sub->add_option("--clay", o->clay, "Clay preset for the force report")->capture_default_str();
  sub->add_option("--speed", o->speed_m_per_s, "Cutting speed for the force report (m/s)")
      ->capture_default_str();
  on_chosen(sub, ctx, [ctx, o]() {
    sc::Rake rake;
    try {
      if (!o->rake_file.empty()) {
        rake = sc::load_rake(o->rake_file);
      } else {
        rake.profile = o->sagitta_m > 0.0 ? sc::RakeProfile::arc(o->width_m, o->sagitta_m)
                                          : sc::RakeProfile::straight(o->width_m);
      }
      sc::validate(rake);
    } catch (const std::invalid_argument& e) {
      throw UsageError(std::string("scrape: ") + e.what());
    }
    const sc::ClayMaterial* clay = sc::find_clay(o->clay);
    if (clay == nullptr) {
      std::string names;
      for (const auto& c : sc::clay_presets()) names += (names.empty() ? "" : ", ") + std::string(c.name);
      throw UsageError("scrape --clay '" + o->clay + "': expected one of " + names);
    }
    if (!(o->speed_m_per_s > 0.0)) {
      throw UsageError("scrape --speed: expected a value > 0");
    }
    const V3 up = parse_point("--up", o->up);
    if (!(up.norm() > 0.0)) throw UsageError("scrape --up: expected a non-zero direction");
    std::vector<std::pair<V3, V3>> passes;
    for (const auto& p : o->passes) {
      const auto semi = p.find(';');
      if (semi == std::string::npos) {
        throw UsageError("scrape --pass '" + p + "': expected \"AX,AY,AZ;BX,BY,BZ\"");
      }
      const V3 a = parse_point("--pass", p.substr(0, semi));
      const V3 b = parse_point("--pass", p.substr(semi + 1));
      const V3 d = b - a;
      if ((d - d.dot(up.normalized()) * up.normalized()).norm() < 1e-9) {
        throw UsageError("scrape --pass '" + p + "': the pass must move across the blade (not along --up)");
      }
      passes.emplace_back(a, b);
    }

    modeling::TriMesh mesh = modeling::read_mesh(o->in);
    double mean_edge = 0.0;
    for (auto e : mesh.edges()) mean_edge += mesh.calc_edge_length(e);
    mean_edge /= std::max<std::size_t>(1, mesh.n_edges());
    sc::RemovalParams rp;
    rp.max_edge_m = o->max_edge_m > 0.0 ? o->max_edge_m : std::max(1e-4, 0.6 * mean_edge);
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
      const V3 velocity = o->speed_m_per_s * (b - a).normalized();
      const sc::RakeForce force = sc::rake_force(patch, rake, fp, Tm, velocity);

      editor.begin_change("scrape");
      const sc::RemovalReport r = sc::remove_material(editor, rake, Ta, Tb, rp);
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
    modeling::write_mesh(mesh, o->out);
    if (ctx.global->json) {
      std::cout << nlohmann::json{{"in", o->in},
                                  {"out", o->out},
                                  {"passes", report},
                                  {"vertices", info.vertices},
                                  {"faces", info.faces},
                                  {"closed", info.closed},
                                  {"manifold", info.manifold},
                                  {"volume_m3", info.volume ? nlohmann::json(*info.volume)
                                                            : nlohmann::json()}}
                       .dump(2)
                << "\n";
    } else {
      std::cout << o->in << " -> " << o->out << ": " << passes.size() << " passes, "
                << info.faces << " faces" << (info.manifold ? "" : " (not manifold)") << "\n";
      for (const auto& p : report) {
        std::cout << "  pass " << p["pass"].get<int>() << ": removed "
                  << p["removed_m3"].get<double>() * 1e6 << " cm^3, force at mid-pass "
                  << p["force_n"].get<double>() << " N (left " << p["left_hand_n"].get<double>()
                  << ", right " << p["right_hand_n"].get<double>() << ")\n";
      }
    }
    return 0;
  });
}

}  // namespace sb::app
