// Figures of the haptic workstation runtime: the full haptic loop (simulated workstation, sample
// checks, a proxy scene on the newest snapshot, guards, writes) on the steady clock at 1 kHz and
// 4 kHz while a CPU-heavy simulation thread and the offscreen stereo renderer (when a Vulkan
// device is there; haptics.bench.renderer_running says whether) run beside it, with sleep-then-spin waiting against
// the plain-sleep baseline in the same run; and one proxy update against a 1M-triangle mesh,
// against the brute-force segment test over every triangle as the baseline.
#include <atomic>
#include <chrono>
#include <cmath>
#include <memory>
#include <random>
#include <thread>

#include "app/bench.h"
#include "render/scene.h"
#include "render/stereo_renderer.h"
#include "haptics/haptic_loop.h"
#include "haptics/render/proxy.h"
#include "haptics/sim/sim_workstation.h"

namespace sb::app {
namespace {
using namespace sb::haptics;

struct Ball {
  Eigen::Vector3d c{0.2, -0.06, 0.2};
  double r = 0.1;
  static double field(const void* p, const Eigen::Vector3d& x) {
    const auto* b = static_cast<const Ball*>(p);
    return (x - b->c).norm() - b->r;
  }
  static Eigen::Vector3d gradient(const void* p, const Eigen::Vector3d& x) {
    const auto* b = static_cast<const Ball*>(p);
    return (x - b->c).normalized();
  }
};

class BallScene final : public HapticScene {
 public:
  void evaluate(const ForceQuery& q, ContactState& s, ForceOutput& out) const noexcept override {
    const haptics::render::ImplicitProxy proxy({&Ball::field, &Ball::gradient, &ball_, 1.0});
    const haptics::render::VirtualCoupling coupling;
    for (int h = 0; h < kHands; ++h) {
      if (q.hands[h].tracked) {
        const Eigen::Vector3d p = q.hands[h].T_world_tracker.translation();
        proxy.update(s.proxies[h], p);
        if (s.proxies[h].in_contact) {
          out.hands[h].wrist_n = coupling.force_n(s.proxies[h].position_m, p, {}, {});
        }
      }
    }
  }

 private:
  Ball ball_;
};

// A CPU-heavy "simulation" thread: dense floating-point work, publishing snapshots at 100 Hz.
class Load {
 public:
  explicit Load(SnapshotExchange<HapticScene>& scenes, SteadyClock& clock)
      : thread_([this, &scenes, &clock] {
          std::vector<double> field(1 << 16, 1.0);
          std::int64_t next = clock.now_ns();
          while (!stop_.load(std::memory_order_relaxed)) {
            for (std::size_t i = 1; i < field.size(); ++i) {
              field[i] = std::sqrt(field[i] * 1.0000001 + field[i - 1] * 1e-9);
            }
            if (clock.now_ns() >= next) {
              auto s = std::make_shared<BallScene>();
              s->published_ns = clock.now_ns();
              scenes.publish(std::move(s));
              next += 10'000'000;
            }
          }
          sink_ = field[field.size() / 2];
        }) {}
  ~Load() {
    stop_.store(true);
    thread_.join();
  }

 private:
  std::atomic<bool> stop_{false};
  double sink_ = 0.0;
  std::thread thread_;
};

// The offscreen stereo renderer drawing a sphere continuously, as the display thread would.
class RenderLoad {
 public:
  RenderLoad() {
    try {
      ctx_ = sb::render::make_offscreen_context(false);
    } catch (const std::exception&) {
      return;  // no Vulkan device: the loop is measured beside the simulation thread only
    }
    thread_ = std::thread([this] {
      sb::render::RendererOptions o;
      o.width = 640;
      o.height = 360;
      sb::render::StereoRenderer r(ctx_, o);
      const sb::render::MeshData mesh = sb::render::make_sphere(0.2F, {0, 0, 0}, {0.8F, 0.6F, 0.5F}, 128, 64);
      sb::render::Scene scene;
      sb::render::MeshInstance m;
      m.mesh = &mesh;
      scene.meshes.push_back(m);
      const sb::render::StereoViews views = sb::render::workbench_views(sb::render::WorkbenchSetup{});
      while (!stop_.load(std::memory_order_relaxed)) {
        r.render(scene, views);
        frames_.fetch_add(1, std::memory_order_relaxed);
      }
    });
  }
  ~RenderLoad() {
    stop_.store(true);
    if (thread_.joinable()) {
      thread_.join();
    }
  }
  bool running() const { return thread_.joinable(); }
  std::uint64_t frames() const { return frames_.load(); }

 private:
  std::shared_ptr<sb::render::VulkanContext> ctx_;
  std::atomic<bool> stop_{false};
  std::atomic<std::uint64_t> frames_{0};
  std::thread thread_;
};

LoopSummary run_haptic_loop(double rate_hz, WaitStrategy wait, double duration_s) {
  SteadyClock clock;
  sim::SimWorkstation sim(clock, {});
  HapticLoop loop(clock, sim.devices(),
                  HapticLoopConfig{.rate_hz = rate_hz, .wait = wait, .arm_on_start = true});
  for (int h = 0; h < kHands; ++h) {
    loop.set_T_world_ref(h, sim.ground_truth().mounts[h].T_world_base);
  }
  SnapshotExchange<HapticScene> scenes;
  auto first = std::make_shared<BallScene>();
  first->published_ns = clock.now_ns();
  scenes.publish(first);
  loop.set_scenes(&scenes);
  Load load(scenes, clock);
  loop.run(static_cast<std::uint64_t>(duration_s * rate_hz));
  return loop.summary();
}

// A closed UV sphere with about n triangles.
void uv_sphere(int rings, int segments, std::vector<double>& v, std::vector<std::uint32_t>& t) {
  const double r = 0.1;
  v = {0.0, r, 0.0};
  for (int i = 1; i < rings; ++i) {
    const double th = M_PI * i / rings;
    for (int j = 0; j < segments; ++j) {
      const double ph = 2.0 * M_PI * j / segments;
      v.insert(v.end(), {r * std::sin(th) * std::cos(ph), r * std::cos(th), r * std::sin(th) * std::sin(ph)});
    }
  }
  v.insert(v.end(), {0.0, -r, 0.0});
  const auto idx = [segments](int ring, int j) {
    return static_cast<std::uint32_t>(1 + (ring - 1) * segments + (j % segments));
  };
  const auto south = static_cast<std::uint32_t>(v.size() / 3 - 1);
  for (int j = 0; j < segments; ++j) {
    t.insert(t.end(), {0U, idx(1, j + 1), idx(1, j)});
    t.insert(t.end(), {south, idx(rings - 1, j), idx(rings - 1, j + 1)});
  }
  for (int i = 1; i < rings - 1; ++i) {
    for (int j = 0; j < segments; ++j) {
      t.insert(t.end(), {idx(i, j), idx(i, j + 1), idx(i + 1, j)});
      t.insert(t.end(), {idx(i, j + 1), idx(i + 1, j + 1), idx(i + 1, j)});
    }
  }
}

double p99(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v[static_cast<std::size_t>(0.99 * static_cast<double>(v.size() - 1))];
}

}  // namespace

std::vector<Figure> bench_haptics(const BenchOptions& options) {
  std::vector<Figure> out;
  const double each_s = std::max(0.2, options.duration_s * 0.5);
  RenderLoad renderer;
  const auto frames0 = renderer.frames();
  for (const double rate : {1000.0, 4000.0}) {
    const auto sleep = run_haptic_loop(rate, WaitStrategy::kSleep, each_s);
    const auto spin = run_haptic_loop(rate, WaitStrategy::kSleepThenSpin, each_s);
    const std::string prefix = "haptics.loop_" + std::to_string(static_cast<int>(rate)) + "hz.";
    const double period_us = 1e6 / rate;
    out.push_back(lower_is_better(prefix + "lateness_p50_us", spin.lateness_p50_us, "us", sleep.lateness_p50_us));
    out.push_back(lower_is_better(prefix + "lateness_p99_us", spin.lateness_p99_us, "us",
                                  sleep.lateness_p99_us, period_us / 10.0));
    out.push_back(lower_is_better(prefix + "lateness_p999_us", spin.lateness_p999_us, "us", sleep.lateness_p999_us));
    out.push_back(higher_is_better(prefix + "on_time_fraction", spin.on_time_fraction, "fraction",
                                   sleep.on_time_fraction, 0.999));
    out.push_back(lower_is_better(prefix + "missed_deadlines", static_cast<double>(spin.missed_deadlines),
                                  "ticks", static_cast<double>(sleep.missed_deadlines)));
    out.push_back(lower_is_better(prefix + "work_p99_us", spin.work_p99_us, "us", sleep.work_p99_us));
  }

  out.push_back(higher_is_better("haptics.bench.renderer_running", renderer.running() ? 1.0 : 0.0, "bool",
                                 std::nullopt));
  out.push_back(higher_is_better("haptics.bench.renderer_frames", static_cast<double>(renderer.frames() - frames0),
                                 "frames", std::nullopt));

  // Proxy against a 1M-triangle mesh: a hand stroking over and into the sphere.
  std::vector<double> v;
  std::vector<std::uint32_t> t;
  uv_sphere(501, 1000, v, t);
  const haptics::render::TriangleBvh bvh(v, t);
  const haptics::render::MeshProxy proxy(bvh, {.static_friction = 0.2, .dynamic_friction = 0.1});
  haptics::render::ProxyState state;
  std::mt19937_64 rng(1);
  std::normal_distribution<double> jitter(0.0, 0.002);
  std::vector<double> times_us;
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(std::max(0.2, options.duration_s * 0.5));
  double angle = 0.0;
  while (std::chrono::steady_clock::now() < deadline) {
    angle += 0.002;
    const Eigen::Vector3d device(0.095 * std::cos(angle) + jitter(rng), 0.095 * std::sin(angle) + jitter(rng),
                                 0.02 * std::sin(5 * angle));
    const auto a = std::chrono::steady_clock::now();
    proxy.update(state, device);
    const auto b = std::chrono::steady_clock::now();
    times_us.push_back(std::chrono::duration<double, std::micro>(b - a).count());
  }
  // Baseline: the same segment test over every triangle (what the index saves).
  std::vector<double> brute_us;
  for (int k = 0; k < 20; ++k) {
    const Eigen::Vector3d from(0.2, 0.001 * k, 0.0);
    const Eigen::Vector3d to(0.0, 0.001 * k, 0.0);
    const auto a = std::chrono::steady_clock::now();
    double best = 2.0;
    for (std::size_t i = 0; i + 2 < t.size(); i += 3) {
      const Eigen::Vector3d p0(v[3 * t[i]], v[3 * t[i] + 1], v[3 * t[i] + 2]);
      const Eigen::Vector3d e1 = Eigen::Vector3d(v[3 * t[i + 1]], v[3 * t[i + 1] + 1], v[3 * t[i + 1] + 2]) - p0;
      const Eigen::Vector3d e2 = Eigen::Vector3d(v[3 * t[i + 2]], v[3 * t[i + 2] + 1], v[3 * t[i + 2] + 2]) - p0;
      const Eigen::Vector3d d = to - from;
      const Eigen::Vector3d pv = d.cross(e2);
      const double det = e1.dot(pv);
      if (det <= 0.0) {
        continue;
      }
      const Eigen::Vector3d tv = from - p0;
      const double u = tv.dot(pv) / det;
      const Eigen::Vector3d qv = tv.cross(e1);
      const double w = d.dot(qv) / det;
      const double s = e2.dot(qv) / det;
      if (u >= 0 && w >= 0 && u + w <= 1 && s >= 0 && s < best) {
        best = s;
      }
    }
    const auto b = std::chrono::steady_clock::now();
    brute_us.push_back(std::chrono::duration<double, std::micro>(b - a).count() + best * 0.0);
  }
  out.push_back(lower_is_better("haptics.proxy_query_1m.p99_us", p99(times_us), "us", p99(brute_us), 100.0));
  out.push_back(higher_is_better("haptics.proxy_query_1m.triangles", static_cast<double>(bvh.triangle_count()),
                                 "triangles", std::nullopt));
  return out;
}

}  // namespace sb::app
