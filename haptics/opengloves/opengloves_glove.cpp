#include "haptics/opengloves/opengloves_glove.h"
#include "haptics/runtime/clock.h"

#include <fcntl.h>
#include <libserialport.h>
#include <poll.h>
#include <termios.h>
#include <unistd.h>

#include <cmath>
#include <stdexcept>

#include "haptics/opengloves/alpha_encoding.h"

namespace sb::haptics::opengloves {
namespace {

constexpr int kFlex[5][3] = {{kThumbMcp, kThumbIp, kThumbIp},
                             {kIndexMcp, kIndexPip, kIndexDip},
                             {kMiddleMcp, kMiddlePip, kMiddleDip},
                             {kRingMcp, kRingPip, kRingDip},
                             {kLittleMcp, kLittlePip, kLittleDip}};
constexpr double kRange[5][3] = {{0.7, 0.9, 0.0}, {1.4, 1.6, 1.1}, {1.4, 1.6, 1.1}, {1.4, 1.6, 1.1}, {1.4, 1.6, 1.1}};
constexpr int kAbduction[5] = {kThumbAbduction, kMiddleIndexAbduction, kMiddleIndexAbduction,
                               kRingMiddleAbduction, kLittleRingAbduction};
constexpr double kSplayRangeRad = 0.35;

struct Counters {
  std::atomic<std::uint64_t> lines{0}, samples{0}, rejected{0}, dropped{0}, unknown{0},
      disconnects{0}, commands{0};
};

}  // namespace

class OpenGlovesGlove::Impl {
 public:
  Impl(OpenGlovesGlove* owner, Clock& clock, const OpenGlovesConfig& c)
      : owner_(owner), clock_(clock), config_(c), glove_(this, glove_sample_, glove_caps_),
        buttons_(this, button_sample_, buttons_caps_),
        fingers_(this) {
    glove_caps_ = {.name = c.name + ".glove", .kind = DeviceKind::kGlove, .sample_rate_hz = 100.0,
                   .dof_sensed = kGloveAngles};
    buttons_caps_ = {.name = c.name + ".buttons", .kind = DeviceKind::kButtons,
                     .sample_rate_hz = 100.0, .dof_sensed = 11};
    finger_caps_ = {.name = c.name + ".finger_force", .kind = DeviceKind::kFingerForce,
                    .command_rate_hz = c.command_rate_hz, .dof_actuated = kFingers,
                    .max_force_n = c.max_pull_n};
    thread_ = std::thread([this] { run(); });
  }
  ~Impl() {
    stop_.store(true);
    thread_.join();
    close_port();
  }

  // The sensing devices read the newest sample the reader thread stored (none before the
  // first one, none while disconnected); they differ only in the interface and which sample.
  template <class Base, class Sample>
  class SampleDev final : public Base {
   public:
    SampleDev(Impl* m, SeqLock<Sample>& sample, const DeviceCapabilities& caps)
        : m_(m), sample_(sample), caps_(caps) {}
    const DeviceCapabilities& capabilities() const noexcept override { return caps_; }
    bool read(Sample& out) noexcept override {
      Sample s;
      if (!m_->owner_->connected() || !sample_.try_read(s) || s.sequence == 0) {
        return false;
      }
      out = s;
      return true;
    }
    bool connected() const noexcept override { return m_->owner_->connected(); }

   private:
    Impl* m_;
    SeqLock<Sample>& sample_;
    const DeviceCapabilities& caps_;
  };
  class FingersDev final : public FingerForceActuators {
   public:
    explicit FingersDev(Impl* m) : m_(m) {}
    const DeviceCapabilities& capabilities() const noexcept override { return m_->finger_caps_; }
    bool write(const FingerForces& pull_n, std::int64_t) noexcept override {
      if (!m_->owner_->connected()) {
        return false;
      }
      std::array<double, 5> f{};
      for (int i = 0; i < kFingers; ++i) {
        if (!std::isfinite(pull_n[i])) {
          return false;
        }
        f[i] = pull_n[i] / m_->config_.max_pull_n;
      }
      m_->command_.store(f);
      return true;
    }
    bool connected() const noexcept override { return m_->owner_->connected(); }

   private:
    Impl* m_;
  };

  void close_port() {
    if (port_ != nullptr) {
      sp_close(port_);
      sp_free_port(port_);
      port_ = nullptr;
    }
    if (fd_ >= 0) {
      ::close(fd_);
      fd_ = -1;
    }
  }

  bool is_open() const noexcept { return port_ != nullptr || fd_ >= 0; }

  bool open_port() {
    assembler_.reset();
    if (sp_get_port_by_name(config_.port.c_str(), &port_) == SP_OK) {
      if (sp_open(port_, SP_MODE_READ_WRITE) != SP_OK) {
        sp_free_port(port_);
        port_ = nullptr;
        return false;
      }
      sp_set_baudrate(port_, config_.baud);
      sp_set_bits(port_, 8);
      sp_set_parity(port_, SP_PARITY_NONE);
      sp_set_stopbits(port_, 1);
      sp_set_flowcontrol(port_, SP_FLOWCONTROL_NONE);
      return true;
    }
    port_ = nullptr;
    // libserialport only knows ports listed in /sys/class/tty; pseudo-terminals (glove bridges,
    // emulators) are opened directly, raw, with the same settings.
    fd_ = ::open(config_.port.c_str(), O_RDWR | O_NOCTTY | O_CLOEXEC);
    if (fd_ < 0) {
      return false;
    }
    termios t{};
    if (tcgetattr(fd_, &t) != 0 || !isatty(fd_)) {
      ::close(fd_);
      fd_ = -1;
      return false;
    }
    cfmakeraw(&t);
    cfsetspeed(&t, B115200);
    tcsetattr(fd_, TCSANOW, &t);
    return true;
  }

  // Bytes read (0 on timeout), or < 0 when the port is gone.
  int read_some(char* buf, int n, int timeout_ms) {
    if (port_ != nullptr) {
      return sp_blocking_read(port_, buf, static_cast<std::size_t>(n), static_cast<unsigned>(timeout_ms));
    }
    pollfd p{fd_, POLLIN, 0};
    const int r = ::poll(&p, 1, timeout_ms);
    if (r < 0) {
      return -1;
    }
    if (r == 0) {
      return 0;
    }
    if (p.revents & (POLLHUP | POLLERR | POLLNVAL)) {
      if (!(p.revents & POLLIN)) {
        return -1;
      }
    }
    const ssize_t got = ::read(fd_, buf, static_cast<std::size_t>(n));
    return got > 0 ? static_cast<int>(got) : -1;  // 0: end of file, the other side is gone
  }

  int write_some(const char* buf, std::size_t n) {
    if (port_ != nullptr) {
      return sp_nonblocking_write(port_, buf, n);
    }
    return static_cast<int>(::write(fd_, buf, n));
  }

  void on_line(std::string_view line) {
    ++counters_.lines;
    AlphaInput in;
    const DecodeStatus st = decode_alpha_line(line, config_.max_analog, in);
    counters_.unknown += static_cast<std::uint64_t>(in.unknown_keys);
    if (st != DecodeStatus::kOk) {
      ++counters_.rejected;
      return;
    }
    const std::int64_t now = clock_.now_ns();
    GloveSample g = last_glove_;
    g.t_ns = now;
    g.sequence = ++sequence_;
    g.valid = true;
    for (int f = 0; f < 5; ++f) {
      for (int k = 0; k < 3; ++k) {
        if (kRange[f][k] <= 0.0) {
          continue;
        }
        const int j = kFlex[f][k];
        if (in.has_joint[f][k]) {
          g.angles_rad[j] = in.joint[f][k] * kRange[f][k];
          g.raw[j] = in.joint[f][k] * config_.max_analog;
        } else if (in.has_curl[f]) {
          g.angles_rad[j] = in.curl[f] * kRange[f][k];
          g.raw[j] = in.curl_raw[f];
        }
      }
      if (in.has_splay[f] && f != 2) {
        g.angles_rad[kAbduction[f]] = in.splay[f] * kSplayRangeRad;
        g.raw[kAbduction[f]] = in.splay_raw[f];
      }
    }
    last_glove_ = g;
    glove_sample_.store(g);
    ButtonSample b;
    b.t_ns = now;
    b.sequence = g.sequence;
    b.pressed = in.buttons;
    b.axis_x = in.joy_x;
    b.axis_y = in.joy_y;
    b.valid = true;
    button_sample_.store(b);
    ++counters_.samples;
  }

  void run() {
    char buf[256];
    std::int64_t next_open_ns = 0;
    std::int64_t next_command_ns = 0;
    std::uint64_t sent_version = 0;
    SteadyClock wall;
    while (!stop_.load()) {
      if (!is_open()) {
        if (wall.now_ns() >= next_open_ns && open_port()) {
          owner_->connected_.store(true, std::memory_order_release);
        } else {
          next_open_ns = wall.now_ns() + static_cast<std::int64_t>(config_.reconnect_interval_s * 1e9);
          wall.sleep_until_ns(wall.now_ns() + 20'000'000);
          continue;
        }
      }
      const int n = read_some(buf, static_cast<int>(sizeof buf), 20);
      if (n < 0) {
        lost();
        continue;
      }
      if (n > 0) {
        assembler_.feed(buf, static_cast<std::size_t>(n), [this](std::string_view l) { on_line(l); });
        counters_.dropped.store(assembler_.dropped_lines());
      }
      if (command_.version() != sent_version && wall.now_ns() >= next_command_ns) {
        sent_version = command_.version();
        char out[64];
        const std::size_t len = encode_force_feedback(command_.load(), out, sizeof out);
        if (write_some(out, len) < 0) {
          lost();
          continue;
        }
        ++counters_.commands;
        next_command_ns = wall.now_ns() + static_cast<std::int64_t>(1e9 / config_.command_rate_hz);
      }
    }
    // Stopping: zero pull is the last thing the glove is told.
    if (is_open()) {
      char out[64];
      const std::size_t len = encode_force_feedback(std::array<double, 5>{}, out, sizeof out);
      write_some(out, len);
    }
  }

  void lost() {
    close_port();
    if (owner_->connected_.exchange(false)) {
      ++counters_.disconnects;
    }
  }

  OpenGlovesGlove* owner_;
  Clock& clock_;
  OpenGlovesConfig config_;
  DeviceCapabilities glove_caps_, buttons_caps_, finger_caps_;
  SampleDev<Glove, GloveSample> glove_;
  SampleDev<Buttons, ButtonSample> buttons_;
  FingersDev fingers_;
  SeqLock<GloveSample> glove_sample_;
  SeqLock<ButtonSample> button_sample_;
  SeqLock<std::array<double, 5>> command_;
  GloveSample last_glove_{};
  std::uint64_t sequence_ = 0;
  LineAssembler assembler_;
  sp_port* port_ = nullptr;
  int fd_ = -1;
  Counters counters_;
  std::atomic<bool> stop_{false};
  std::thread thread_;
};

OpenGlovesGlove::OpenGlovesGlove(Clock& clock, const OpenGlovesConfig& config) {
  if (config.port.empty() || config.baud <= 0 || config.max_analog <= 0 ||
      !(config.max_pull_n > 0.0) || !(config.command_rate_hz > 0.0)) {
    throw std::invalid_argument("opengloves: port must be named and baud, max_analog, "
                                "max_pull_n, command_rate_hz positive");
  }
  impl_ = std::make_unique<Impl>(this, clock, config);
}

OpenGlovesGlove::~OpenGlovesGlove() = default;
Glove& OpenGlovesGlove::glove() noexcept { return impl_->glove_; }
Buttons& OpenGlovesGlove::buttons() noexcept { return impl_->buttons_; }
FingerForceActuators& OpenGlovesGlove::finger_force() noexcept { return impl_->fingers_; }

OpenGlovesStats OpenGlovesGlove::stats() const noexcept {
  const Counters& c = impl_->counters_;
  return {c.lines.load(), c.samples.load(), c.rejected.load(), c.dropped.load(),
          c.unknown.load(), c.disconnects.load(), c.commands.load()};
}

}  // namespace sb::haptics::opengloves
