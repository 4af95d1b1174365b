// `sculptbench demo --out DIR`: the main job. It grows with every capability; today it builds
// the starting models (a subdivided icosphere and a torus), writes them as mesh files, reads
// them back through the validating loader and reports their mesh-info.
#include <spdlog/spdlog.h>

#include <filesystem>
#include <iostream>
#include <memory>
#include <nlohmann/json.hpp>

#include "app/command.h"
#include "app/demo_stereo.h"
#include "app/mesh_report.h"
#include "modeling/mesh/primitives.h"

namespace sb::app {
namespace fs = std::filesystem;

namespace {

struct DemoOptions {
  std::string out = "out/demo";
  int sphere_subdivisions = 4;
};

int run_demo(const DemoOptions& o, const GlobalOptions& global) {
  std::error_code ec;
  fs::create_directories(o.out, ec);
  if (ec) {
    throw UsageError("--out " + o.out + ": cannot create the folder: " + ec.message());
  }
  struct Model {
    std::string file;
    modeling::TriMesh mesh;
    modeling::MeshWriteOptions write;
  };
  // The workbench frame is in metres: models sized to sit on a 1 m x 0.6 m screen.
  std::vector<Model> models;
  models.push_back({"icosphere.ply",
                    modeling::make_icosphere(0.12, o.sphere_subdivisions, {-0.16, 0.0, 0.0}),
                    {.binary = true}});
  modeling::TriMesh torus = modeling::make_torus(0.1, 0.035, 96, 48);
  for (const auto v : torus.vertices()) {
    torus.point(v) += OpenMesh::Vec3d(0.16, 0.0, 0.0);
  }
  models.push_back({"torus.obj", std::move(torus), {}});

  nlohmann::json report = nlohmann::json::array();
  for (const auto& m : models) {
    const fs::path path = fs::path(o.out) / m.file;
    modeling::write_mesh(m.mesh, path, m.write);
    modeling::MeshLoadReport load;
    const auto back = modeling::read_mesh(path, &load);
    const auto info = modeling::compute_mesh_info(back, load.repairs());
    if (global.json) {
      auto j = mesh_info_json(info);
      j["file"] = path.string();
      report.push_back(j);
    } else {
      std::cout << mesh_info_text(path.string(), info);
    }
  }
  std::vector<const modeling::TriMesh*> stereo_meshes;
  for (const auto& m : models) {
    stereo_meshes.push_back(&m.mesh);
  }
  const nlohmann::json stereo = write_demo_stereo(stereo_meshes, o.out);
  if (global.json) {
    std::cout << nlohmann::json{{"out", o.out}, {"models", report}, {"stereo", stereo}}.dump(2)
              << "\n";
  } else {
    std::cout << "demo: wrote " << models.size() << " models to " << o.out << "\n";
    for (const auto& f : stereo.value("files", nlohmann::json::array())) {
      std::cout << "demo: wrote stereo frame " << f.get<std::string>() << "\n";
    }
  }
  return 0;
}

}  // namespace

void add_demo_command(CLI::App& app, CommandContext ctx) {
  auto* sub = app.add_subcommand("demo", "Run the demonstration session on the simulated workstation");
  auto o = std::make_shared<DemoOptions>();
  sub->add_option("--out", o->out, "Folder for everything the demo writes")->capture_default_str();
  sub->add_option("--sphere-subdivisions", o->sphere_subdivisions, "Icosphere subdivision level")
      ->check(CLI::Range(0, 7))
      ->capture_default_str();
  on_chosen(sub, ctx, [ctx, o]() { return run_demo(*o, *ctx.global); });
}

}  // namespace sb::app
