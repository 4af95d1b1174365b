// `sculptbench mesh-info FILE` and `sculptbench convert IN OUT`.
#include <iostream>
#include <memory>

#include <spdlog/spdlog.h>

#include "app/cli_checks.h"
#include "app/command.h"
#include "app/mesh_report.h"

namespace sb::app {

void add_mesh_info_command(CLI::App& app, CommandContext ctx) {
  auto* sub = app.add_subcommand("mesh-info", "Topology and geometry of a mesh file");
  auto file = std::make_shared<std::string>();
  sub->add_option("FILE", *file, "Mesh file (.obj .ply .stl .off .om)")->required();
  on_chosen(sub, ctx, [ctx, file]() {
    modeling::MeshLoadReport report;
    const auto mesh = modeling::read_mesh(*file, &report);
    const auto info = modeling::compute_mesh_info(mesh, report.repairs());
    for (const auto& w : load_warnings(*file, report, info)) {
      spdlog::warn("{}", w);
    }
    if (ctx.global->json) {
      auto j = mesh_info_json(info);
      j["file"] = *file;
      j["format"] = modeling::format_name(report.format);
      j["binary"] = report.binary;
      j["faces_dropped"] = report.faces_dropped;
      j["vertices_split"] = report.vertices_split;
      j["vertex_normals"] = report.normals_from_file ? "file" : "faces";
      std::cout << j.dump(2) << "\n";
    } else {
      std::cout << mesh_info_text(*file, info) << "  vertex normals "
                << (report.normals_from_file ? "from the file" : "from the faces (area-weighted)")
                << "\n";
    }
    return 0;
  });
}

void add_convert_command(CLI::App& app, CommandContext ctx) {
  auto* sub = app.add_subcommand("convert", "Convert a mesh file; formats follow the extensions");
  struct Options {
    std::string in, out;
    bool binary = false;
    int precision = 10;
  };
  auto o = std::make_shared<Options>();
  sub->add_option("IN", o->in, "Input mesh file")->required();
  sub->add_option("OUT", o->out, "Output mesh file (written atomically)")->required();
  sub->add_flag("--binary", o->binary, "Binary PLY, STL or OFF (OM is always binary)");
  sub->add_option("--precision", o->precision, "Significant digits in text formats")
      ->check(finite_range(3, 17))
      ->capture_default_str();
  on_chosen(sub, ctx, [ctx, o]() {
    const modeling::MeshFormat format = modeling::format_from_path(o->out);  // before reading
    require_output_path("OUT", o->out);
    if (o->binary && format == modeling::MeshFormat::kObj) {
      spdlog::warn("convert --binary: OBJ has no binary form; {} is written as text", o->out);
    }
    modeling::MeshLoadReport report;
    const auto mesh = modeling::read_mesh(o->in, &report);
    const auto info = modeling::compute_mesh_info(mesh, report.repairs());
    for (const auto& w : load_warnings(o->in, report, info)) {
      spdlog::warn("{}", w);
    }
    modeling::write_mesh(mesh, o->out, {.binary = o->binary,
                                        .precision = o->precision,
                                        .vertex_normals = report.normals_from_file});
    if (ctx.global->json) {
      std::cout << nlohmann::json{{"in", o->in}, {"out", o->out}, {"vertices", info.vertices},
                                  {"faces", info.faces}}
                       .dump(2)
                << "\n";
    } else {
      std::cout << o->in << " -> " << o->out << " (" << info.vertices << " vertices, "
                << info.faces << " faces)\n";
    }
    return 0;
  });
}

}  // namespace sb::app
