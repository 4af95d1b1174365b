// `sculptbench render MESH --out PATH`: one stereo frame of a mesh file, offscreen (the default,
// and the only path on a headless machine) or in a window with --window.
#include <algorithm>
#include <array>
#include <cmath>
#include <filesystem>
#include <iostream>
#include <limits>
#include <memory>

#include <Eigen/Geometry>
#include <glm/gtc/matrix_transform.hpp>
#include <nlohmann/json.hpp>
#include <spdlog/spdlog.h>

#include "app/cli_checks.h"
#include "app/command.h"
#include "app/render_support.h"
#include "modeling/mesh/mesh_io.h"
#include "render/image.h"
#include "render/stereo_renderer.h"
#include "render/window.h"

namespace sb::app {
namespace fs = std::filesystem;

namespace {

struct RenderOptions {
  std::string mesh;
  std::string setup;  // empty: the view file's, else workbench
  std::string head;
  std::optional<float> ipd;
  std::string size = "1280x720";
  std::string output = "sbs";
  std::string shading = "phong";
  std::string out;
  std::string view;
  float model_scale = 1.0F;
  std::string model_offset = "0,0,0";
  bool fit = false;
  bool wireframe = false;
  std::string overlay;
  std::string gpu;
  bool validation = false;
  std::string stereo_path = "auto";
  bool window = false;
};

render::Shading parse_shading(const std::string& s) {
  if (s == "phong") return render::Shading::kPhong;
  if (s == "zebra") return render::Shading::kZebra;
  if (s == "normals") return render::Shading::kNormals;
  if (s == "height") return render::Shading::kScalar;
  throw UsageError("--shading: '" + s + "'; expected phong, zebra, normals or height");
}

int run_render(const RenderOptions& o, const GlobalOptions& global) {
  const auto mode = render::parse_output_mode(o.output);
  if (!mode) {
    throw UsageError("--output: '" + o.output + "'; expected separate, sbs, tb, anaglyph or mono");
  }
  const render::Shading shading = parse_shading(o.shading);
  const auto [width, height] = parse_size(o.size, "--size");
  if (!(o.model_scale > 0.0F) || !std::isfinite(o.model_scale)) {
    throw UsageError("--model-scale: expected a finite number > 0, got " +
                     std::to_string(o.model_scale));
  }
  const glm::vec3 offset = parse_vec3(o.model_offset, "--model-offset");
  if (o.out.empty() && !o.window) {
    throw UsageError("--out: required (the PNG to write), unless --window");
  }
  if (!o.out.empty()) {
    require_output_path("--out", o.out);
    if (*mode != render::OutputMode::kSeparate || fs::path(o.out).has_extension()) {
      require_png_name("--out", o.out);  // (separate adds _left.png, _right.png to a bare name)
    }
  }
  ViewOptions vo;
  vo.setup = o.setup;
  if (!o.head.empty()) vo.head = parse_vec3(o.head, "--head");
  if (o.ipd) {
    if (!(*o.ipd >= 0.0F && *o.ipd < 0.5F)) {
      throw UsageError("--ipd: expected 0 <= ipd < 0.5 m, got " + std::to_string(*o.ipd));
    }
    vo.ipd_m = o.ipd;
  }
  vo.view_file = o.view;

  modeling::MeshLoadReport load;
  modeling::TriMesh tri = modeling::read_mesh(o.mesh, &load);
  glm::mat4 model = glm::translate(glm::mat4(1.0F), offset);
  if (o.fit && tri.n_vertices() > 0) {
    // Centre the bounding box on the offset and scale its largest side to 0.4 m x model-scale.
    // The centre is taken off in double precision before the positions become floats (a mesh
    // a kilometre or more from its origin lost its shape in float first).
    Eigen::AlignedBox3d box;
    for (const auto v : tri.vertices()) {
      const auto& p = tri.point(v);
      box.extend(Eigen::Vector3d(p[0], p[1], p[2]));
    }
    const Eigen::Vector3d c = box.center();
    for (const auto v : tri.vertices()) {
      tri.point(v) -= modeling::TriMesh::Point(c.x(), c.y(), c.z());
    }
    const double extent = std::max(box.sizes().maxCoeff(), 1e-9);
    model = glm::scale(model, glm::vec3(static_cast<float>(0.4 / extent) * o.model_scale));
  } else {
    model = glm::scale(model, glm::vec3(o.model_scale));
  }
  // A file's own normals (a polygonised field's gradient, say) are drawn as they are.
  render::MeshData mesh = to_render_mesh(
      tri, kClayColor, load.normals_from_file ? RenderNormals::kMesh : RenderNormals::kFromFaces);
  if (mesh.vertex_count() > 0) {
    std::array<glm::vec3, 2> world{glm::vec3(std::numeric_limits<float>::max()),
                                   glm::vec3(std::numeric_limits<float>::lowest())};
    for (std::size_t i = 0; i < mesh.vertex_count(); ++i) {
      const glm::vec3 p(model * glm::vec4(mesh.positions[3 * i], mesh.positions[3 * i + 1],
                                          mesh.positions[3 * i + 2], 1.0F));
      world[0] = glm::min(world[0], p);
      world[1] = glm::max(world[1], p);
    }
    if (glm::all(glm::lessThanEqual(world[0], world[1])) &&
        std::isfinite(world[0].x + world[0].y + world[0].z + world[1].x + world[1].y +
                      world[1].z)) {
      vo.depth_of = world;
    }
  }
  const render::StereoViews views =
      make_views(vo, static_cast<float>(width) / static_cast<float>(height));
  if (shading == render::Shading::kScalar) {
    // Height in the world frame through the pseudo-colour scale.
    for (std::size_t i = 0; i < mesh.vertex_count(); ++i) {
      mesh.scalars.push_back((model * glm::vec4(mesh.positions[3 * i], mesh.positions[3 * i + 1],
                                                mesh.positions[3 * i + 2], 1.0F)).y);
    }
  }
  render::Scene scene;
  render::MeshInstance inst;
  inst.mesh = &mesh;
  inst.model = model;
  inst.style.shading = shading;
  inst.style.wireframe = o.wireframe;
  if (shading == render::Shading::kScalar && !mesh.scalars.empty()) {
    const auto [mn, mx] = std::minmax_element(mesh.scalars.begin(), mesh.scalars.end());
    inst.style.scalar_min = *mn;
    inst.style.scalar_max = *mx;
  }
  scene.meshes.push_back(inst);
  scene.clear_color = {0.07F, 0.08F, 0.10F, 1.0F};
  if (vo.depth_of) {
    // The light stays in the world, but on the viewer's side of the model: from behind it (a
    // monitor camera anywhere around it) the model was an unlit silhouette. Mirrored across the
    // plane the line of sight is normal to, it lights what the eye sees as it lights the front.
    const glm::vec3 centre = 0.5F * ((*vo.depth_of)[0] + (*vo.depth_of)[1]);
    const glm::vec3 sight = views.mono.position - centre;
    const float length = glm::length(sight);
    if (length > 0.0F) {
      const glm::vec3 a = sight / length;
      const float along = glm::dot(scene.light_direction, a);
      if (along < 0.0F) {
        scene.light_direction -= 2.0F * along * a;
      }
    }
  }
  if (!o.overlay.empty()) {
    scene.texts.push_back({o.overlay, {12.0F, 12.0F}, 2.0F, {1.0F, 0.9F, 0.3F}, 0.0F});
  }

  render::StereoPath path = render::StereoPath::kAuto;
  if (o.stereo_path == "multiview") path = render::StereoPath::kMultiview;
  if (o.stereo_path == "twopass") path = render::StereoPath::kTwoPass;

  if (o.window) {
    if (!render::display_available()) {
      throw UsageError("--window: no display (DISPLAY is not set); render to --out instead");
    }
    render::WindowOptions wo;
    wo.width = *mode == render::OutputMode::kSideBySide ? 2 * width : width;
    wo.height = *mode == render::OutputMode::kTopBottom ? 2 * height : height;
    wo.validation = o.validation;
    wo.gpu_name = o.gpu;
    if (*mode == render::OutputMode::kSeparate) {
      throw UsageError(
          "--output: separate cannot be shown in one window; expected sbs, tb, anaglyph or mono "
          "with --window (for two projectors, sbs on a desktop that spans both)");
    }
    wo.output = *mode;
    render::StereoWindow window(wo);
    while (!window.should_close()) {
      window.poll_events();
      window.draw(scene, views);
    }
    return 0;
  }

  std::shared_ptr<render::VulkanContext> ctx;
  try {
    ctx = render::make_offscreen_context(o.validation, o.gpu);
  } catch (const render::VulkanError& e) {
    if (!o.gpu.empty() && ctx == nullptr) {
      throw UsageError("--gpu " + o.gpu + ": " + e.what());  // the named device is not there
    }
    throw;
  }
  spdlog::info("render: {} on {}", o.mesh, ctx->device_name());
  render::RendererOptions ro;
  ro.width = width;
  ro.height = height;
  ro.path = path;
  if (path == render::StereoPath::kMultiview && ctx->features().multiview_drops_clipped_draws) {
    spdlog::warn(
        "--stereo-path multiview: {}'s multiview pass loses primitives in the right eye "
        "where the model runs past the image's edge; auto draws two passes here",
        ctx->device_name());
  }
  render::StereoRenderer renderer(ctx, ro);
  std::vector<fs::path> written;
  if (*mode == render::OutputMode::kMono) {
    const render::Image img = renderer.render_mono(scene, views.mono);
    render::write_png(img, o.out);
    written.push_back(o.out);
  } else {
    written = render::write_stereo(renderer.render(scene, views), *mode, o.out);
  }
  const auto counts = ctx->validation().counts();
  if (o.validation && counts.problems() > 0) {
    for (const auto& m : counts.messages) {
      spdlog::error("vulkan validation: {}", m);
    }
    throw std::runtime_error("Vulkan validation reported " + std::to_string(counts.errors) +
                             " errors and " + std::to_string(counts.warnings) + " warnings");
  }
  if (global.json) {
    nlohmann::json j;
    j["device"] = ctx->device_name();
    j["multiview"] = renderer.multiview();
    j["triangles"] = mesh.triangle_count();
    j["files"] = nlohmann::json::array();
    for (const auto& p : written) j["files"].push_back(p.string());
    j["validation"] = {{"enabled", o.validation}, {"errors", counts.errors},
                       {"warnings", counts.warnings}};
    std::cout << j.dump(2) << "\n";
  } else {
    for (const auto& p : written) std::cout << "render: wrote " << p.string() << "\n";
  }
  return 0;
}

}  // namespace

void add_render_command(CLI::App& app, CommandContext ctx) {
  auto* sub = app.add_subcommand("render", "Render a stereo frame of a mesh file to PNG (offscreen)");
  auto o = std::make_shared<RenderOptions>();
  sub->add_option("MESH", o->mesh, "Mesh file (OBJ, PLY, STL, OFF, OM)")->required();
  sub->add_option("--setup", o->setup, "Stereo set-up (default: the --view file's, else workbench)")
      ->check(CLI::IsMember({"workbench", "hmd", "monitor"}));
  sub->add_option("--head", o->head,
                  "Head (workbench, hmd) or camera (monitor) position X,Y,Z in metres "
                  "(default 0,0,0.6)");
  sub->add_option("--ipd", o->ipd, "Interpupillary distance in metres (default 0.064)");
  sub->add_option("--size", o->size, "Per-eye image size WxH")->capture_default_str();
  sub->add_option("--output", o->output, "separate, sbs, tb, anaglyph or mono")
      ->capture_default_str();
  sub->add_option("--shading", o->shading, "phong, zebra, normals or height")
      ->capture_default_str();
  sub->add_option("--out", o->out, "PNG to write (separate: PATH_left.png and PATH_right.png)");
  sub->add_option("--view", o->view, "JSON description of the set-up (see README)");
  sub->add_option("--model-scale", o->model_scale, "Scale applied to the mesh")
      ->capture_default_str();
  sub->add_option("--model-offset", o->model_offset, "Where the model sits, X,Y,Z in metres")
      ->capture_default_str();
  sub->add_flag("--fit", o->fit, "Centre the model and scale its largest side to 0.4 m");
  sub->add_flag("--wireframe", o->wireframe, "Draw the edges over the surface");
  sub->add_option("--overlay", o->overlay, "Text drawn on top in both eyes");
  sub->add_option("--gpu", o->gpu, "Use the Vulkan device whose name contains NAME");
  sub->add_flag("--vk-validation", o->validation,
                "Khronos validation layer on; any error or warning fails the command");
  sub->add_option("--stereo-path", o->stereo_path, "auto, multiview or twopass")
      ->check(CLI::IsMember({"auto", "multiview", "twopass"}))
      ->capture_default_str();
  sub->add_flag("--window", o->window, "Show in a window until it is closed (needs a display)");
  on_chosen(sub, ctx, [ctx, o]() { return run_render(*o, *ctx.global); });
}

}  // namespace sb::app
