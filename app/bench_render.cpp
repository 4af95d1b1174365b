// Figures of the stereo renderer on whatever Vulkan device is chosen (lavapipe on a headless
// machine): a 2 x 1280x720 stereo frame of a 200k-triangle mesh with VK_KHR_multiview against
// the two-pass path in the same run, and streaming a 1M-triangle mesh that changes every frame
// into the ring buffers against a plain memcpy of the same bytes; and a live flow session's view
// of a 1M-vertex mesh edited locally (app/render_support.h RenderMeshSync) against converting and
// streaming the whole mesh after each edit.
#include <algorithm>
#include <chrono>
#include <cstring>
#include <vector>

#include "app/bench.h"
#include "app/render_support.h"
#include "modeling/flow/mutation.h"
#include "modeling/mesh/primitives.h"
#include "render/scene.h"
#include "render/stereo_renderer.h"

namespace sb::app {
namespace {

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v.empty() ? 0.0 : v[v.size() / 2];
}

render::Scene one_mesh(const render::MeshData& mesh) {
  render::Scene scene;
  render::MeshInstance m;
  m.mesh = &mesh;
  scene.meshes.push_back(m);
  return scene;
}

// Median wall time of render() (streaming, drawing both eyes and reading both back), ms.
double frame_ms(const std::shared_ptr<render::VulkanContext>& ctx, render::StereoPath path,
                const render::Scene& scene, const render::StereoViews& views, int frames) {
  render::RendererOptions o;
  o.width = 1280;
  o.height = 720;
  o.path = path;
  render::StereoRenderer r(ctx, o);
  r.render(scene, views);  // warm-up: first-use costs
  std::vector<double> t;
  for (int i = 0; i < frames; ++i) {
    const auto t0 = std::chrono::steady_clock::now();
    r.render(scene, views);
    t.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
  }
  return median(t);
}

}  // namespace

std::vector<Figure> bench_render(const BenchOptions& options) {
  std::vector<Figure> out;
  const auto ctx = render::make_offscreen_context(false);
  render::WorkbenchSetup setup;
  const render::StereoViews views = render::workbench_views(setup);
  // Few frames: lavapipe is slow and the bench must stay short.
  const int frames = std::clamp(static_cast<int>(options.duration_s * 2.0), 3, 20);

  const render::MeshData mesh200k = render::make_sphere(0.2F, {0, 0, 0}, {0.8F, 0.6F, 0.5F}, 448, 224);
  const render::Scene scene = one_mesh(mesh200k);
  const double two_pass = frame_ms(ctx, render::StereoPath::kTwoPass, scene, views, frames);
  if (ctx->features().multiview) {
    const double multi = frame_ms(ctx, render::StereoPath::kMultiview, scene, views, frames);
    out.push_back(lower_is_better("render.stereo_200k_1280x720.frame_ms", multi, "ms", two_pass));
    out.push_back(higher_is_better("render.multiview_vs_twopass.ratio", two_pass / multi, "x",
                                   std::nullopt));
  } else {
    out.push_back(lower_is_better("render.stereo_200k_1280x720.frame_ms", two_pass, "ms", two_pass));
  }

  // 1M triangles, every vertex moved every frame: the whole mesh is streamed each frame.
  render::MeshData mesh1m = render::make_sphere(0.2F, {0, 0, 0}, {0.8F, 0.6F, 0.5F}, 1000, 500);
  render::RendererOptions small;
  small.width = 64;
  small.height = 64;
  render::StereoRenderer r(ctx, small);
  std::vector<double> stream;
  std::vector<double> copy;
  std::vector<std::uint8_t> src;
  std::vector<std::uint8_t> dst;
  // One drawn frame, then streaming alone (drawing 1M triangles on lavapipe takes about a
  // second). The first use of each ring slot grows its buffers (first-touch page faults): warm
  // both slots before measuring.
  r.render(one_mesh(mesh1m), views);
  r.stream_only(one_mesh(mesh1m));
  r.stream_only(one_mesh(mesh1m));
  for (int i = 0; i < std::max(5, frames); ++i) {
    for (std::size_t k = 0; k < mesh1m.positions.size(); ++k) {
      mesh1m.positions[k] *= (i % 2 == 0) ? 1.001F : 0.999F;
    }
    stream.push_back(r.stream_only(one_mesh(mesh1m)).stream_ms);
    // Baseline: one memcpy of the same number of bytes between preallocated buffers (the ring
    // buffers are preallocated too), the floor for any upload.
    const std::size_t bytes = r.last_frame().bytes_streamed;
    if (src.size() != bytes) {
      src.assign(bytes, 1);
      dst.assign(bytes, 0);
    }
    const auto t0 = std::chrono::steady_clock::now();
    std::memcpy(dst.data(), src.data(), bytes);
    copy.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
  }
  out.push_back(lower_is_better("render.upload_1m.ms", median(stream), "ms", median(copy)));

  // The same mesh with change tracking and a local edit each frame (a band of about 5k vertices,
  // as a flow or scraping tool touches), against copying it whole (untracked) in the same run.
  render::MeshData untracked = mesh1m;  // revision 0: copied whole every frame
  render::StereoRenderer whole_renderer(ctx, small);
  whole_renderer.stream_only(one_mesh(untracked));
  whole_renderer.stream_only(one_mesh(untracked));
  render::mark_changed(mesh1m);
  r.stream_only(one_mesh(mesh1m));
  r.stream_only(one_mesh(mesh1m));
  std::vector<double> local;
  std::vector<double> whole;
  const std::uint32_t row = 1001;  // vertices per ring of the sphere
  const std::uint32_t band = 5 * row;
  for (int i = 0; i < std::max(5, frames); ++i) {
    const std::uint32_t first = row * static_cast<std::uint32_t>(100 + 10 * i);
    for (std::uint32_t v = first; v < first + band; ++v) {
      const float dy = (i % 2 == 0) ? 1e-4F : -1e-4F;
      mesh1m.positions[3 * v + 1] += dy;
      untracked.positions[3 * v + 1] += dy;
    }
    render::mark_changed(mesh1m, first, band, false);
    local.push_back(r.stream_only(one_mesh(mesh1m)).stream_ms);
    whole.push_back(whole_renderer.stream_only(one_mesh(untracked)).stream_ms);
  }
  out.push_back(lower_is_better("render.upload_1m_local_edit.ms", median(local), "ms",
                                median(whole)));

  // A live flow session's surface: a 1000 x 1000 grid (1M vertices, 2M triangles) edited through
  // the mesh editor each frame (a 70 x 70 patch, about 5k vertices, moved, and 40 of its edges
  // split), taken by RenderMeshSync from the editor's touch log and streamed; the baseline
  // converts the whole mesh (to_render_mesh) and streams it whole, in the same run.
  {
    modeling::TriMesh grid = modeling::make_grid(0.0, 1.0, 0.0, 1.0, 999, 999);
    modeling::flow::MeshEditor editor(grid);
    modeling::flow::MeshEditor::TouchLog log;
    editor.set_touch_log(&log);
    RenderMeshSync view;
    view.rebuild(grid);
    render::StereoRenderer sync_renderer(ctx, small);
    render::StereoRenderer full_renderer(ctx, small);
    sync_renderer.stream_only(one_mesh(view.data()));
    sync_renderer.stream_only(one_mesh(view.data()));
    std::vector<double> synced;
    std::vector<double> converted;
    std::size_t written = 0;
    for (int i = 0; i < std::max(5, frames); ++i) {
      editor.begin_change("bench");
      const int i0 = 400 + 7 * i;
      for (int z = i0; z < i0 + 70; ++z) {
        for (int x = 450; x < 520; ++x) {
          const modeling::TriMesh::VertexHandle v(x + 1000 * z);
          const Eigen::Vector3d p = editor.point(v);
          editor.move_vertex(v, p + Eigen::Vector3d(0.0, (i % 2 == 0) ? 1e-4 : -1e-4, 0.0));
        }
      }
      for (int k = 0; k < 40; ++k) {
        const modeling::TriMesh::VertexHandle v(460 + k + 1000 * (i0 + 30));
        const auto h = *grid.voh_range(v).begin();
        editor.split_edge(grid.edge_handle(h),
                          0.5 * (editor.point(v) + editor.point(grid.to_vertex_handle(h))));
      }
      editor.commit_change();
      auto t0 = std::chrono::steady_clock::now();
      view.update(grid, log.vertices, log.faces);
      log.clear();
      sync_renderer.stream_only(one_mesh(view.data()));
      synced.push_back(
          std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
      written = view.vertices_written();
      t0 = std::chrono::steady_clock::now();
      render::MeshData whole_mesh = to_render_mesh(grid);
      render::mark_changed(whole_mesh);
      full_renderer.stream_only(one_mesh(whole_mesh));
      converted.push_back(
          std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
    }
    editor.set_touch_log(nullptr);
    out.push_back(lower_is_better(
        "render.flow_view_1m.ms", median(synced),
        "ms (take the edit from the touch log and stream it; " + std::to_string(written) +
            " vertices written; baseline: convert and stream the whole mesh)",
        median(converted)));
  }
  return out;
}

}  // namespace sb::app
