// OpenGloves alpha encoding and the serial driver against a glove emulator on a pseudo-terminal
// pair: garbage bytes, partial lines, unknown keys, out-of-range values, the port vanishing.
#include <fcntl.h>
#include <gtest/gtest.h>
#include <pty.h>
#include <termios.h>
#include <unistd.h>

#include <chrono>
#include <string>
#include <thread>

#include "haptics/opengloves/alpha_encoding.h"
#include "haptics/opengloves/opengloves_glove.h"

namespace sb::haptics::opengloves {
namespace {

TEST(AlphaEncoding, DecodesCurlsSplayJointsJoystickAndButtons) {
  AlphaInput in;
  ASSERT_EQ(decode_alpha_line("A0B1023C512D256E768(AB)512(BB)1023(BAB)100F1023G0HJP511", 1023, in),
            DecodeStatus::kOk);
  EXPECT_DOUBLE_EQ(in.curl[0], 0.0);
  EXPECT_DOUBLE_EQ(in.curl[1], 1.0);
  EXPECT_NEAR(in.curl[2], 0.5, 0.001);
  EXPECT_EQ(in.curl_raw[3], 256);
  EXPECT_NEAR(in.splay[0], 0.0, 0.002);
  EXPECT_DOUBLE_EQ(in.splay[1], 1.0);
  EXPECT_TRUE(in.has_joint[1][1]);
  EXPECT_NEAR(in.joint[1][1], 100.0 / 1023.0, 1e-12);
  EXPECT_DOUBLE_EQ(in.joy_x, 1.0);
  EXPECT_DOUBLE_EQ(in.joy_y, -1.0);
  EXPECT_EQ(in.buttons, kButtonJoystick | kButtonA);
  EXPECT_NEAR(in.trigger, 0.5, 0.001);
  EXPECT_EQ(in.unknown_keys, 0);
}

TEST(AlphaEncoding, SkipsGarbageCountsUnknownKeysRejectsBadValues) {
  AlphaInput in;
  EXPECT_EQ(decode_alpha_line("\x01\xff~~A100##B200", 1023, in), DecodeStatus::kOk);
  EXPECT_EQ(in.curl_raw[0], 100);
  EXPECT_EQ(in.curl_raw[1], 200);
  EXPECT_EQ(decode_alpha_line("A1B2Z9(ZZ)4", 1023, in), DecodeStatus::kOk);
  EXPECT_EQ(in.unknown_keys, 2);
  EXPECT_EQ(decode_alpha_line("A1024", 1023, in), DecodeStatus::kOutOfRange);
  EXPECT_EQ(decode_alpha_line("A4095", 4095, in), DecodeStatus::kOk);
  EXPECT_EQ(decode_alpha_line("(AB512", 1023, in), DecodeStatus::kMalformed);
  EXPECT_EQ(decode_alpha_line("A12345678", 1023, in), DecodeStatus::kMalformed);
  EXPECT_EQ(decode_alpha_line("B", 1023, in), DecodeStatus::kMalformed);  // a curl needs a value
  EXPECT_EQ(decode_alpha_line("123 456", 1023, in), DecodeStatus::kEmpty);
}

TEST(AlphaEncoding, EncodesForceFeedbackClamped) {
  char buf[64];
  const std::size_t n = encode_force_feedback({0.0, 0.5, 1.0, 2.0, NAN}, buf, sizeof buf);
  EXPECT_EQ(std::string(buf, n), "A0B500C1000D1000E0\n");
}

TEST(LineAssembler, JoinsPartialLinesAndDropsOverlongOnes) {
  LineAssembler a;
  std::vector<std::string> lines;
  auto on = [&](std::string_view l) { lines.emplace_back(l); };
  a.feed("A1B", 3, on);
  a.feed("2\r\nC3\n", 6, on);
  const std::string big(300, 'A');
  a.feed(big.data(), big.size(), on);
  a.feed("\nD4\n", 4, on);
  ASSERT_EQ(lines.size(), 3U);
  EXPECT_EQ(lines[0], "A1B2");
  EXPECT_EQ(lines[1], "C3");
  EXPECT_EQ(lines[2], "D4");
  EXPECT_EQ(a.dropped_lines(), 1U);
}

// A glove emulator on the master side of a pty.
class Emulator {
 public:
  Emulator() {
    char name[256] = {};
    EXPECT_EQ(openpty(&master_, &slave_, name, nullptr, nullptr), 0);
    termios t{};
    tcgetattr(slave_, &t);
    cfmakeraw(&t);
    tcsetattr(slave_, TCSANOW, &t);
    // Some sandboxes list no /dev/pts entries; the slave is reachable through its descriptor.
    path_ = ::access(name, F_OK) == 0 ? std::string(name) : "/proc/self/fd/" + std::to_string(slave_);
  }
  ~Emulator() {
    close_master();
    if (slave_ >= 0) {
      ::close(slave_);
    }
  }
  void send(const std::string& s) const { EXPECT_EQ(::write(master_, s.data(), s.size()), static_cast<ssize_t>(s.size())); }
  std::string receive() const {
    std::string out;
    char buf[256];
    fcntl(master_, F_SETFL, O_NONBLOCK);
    ssize_t n;
    while ((n = ::read(master_, buf, sizeof buf)) > 0) {
      out.append(buf, static_cast<std::size_t>(n));
    }
    return out;
  }
  void close_master() {
    if (master_ >= 0) {
      ::close(master_);
      master_ = -1;
    }
  }
  // The driver keeps its own descriptor; close ours so that closing the master ends the line.
  // (Through /proc/self/fd the path needs our descriptor open until the driver has opened it.)
  void release_slave() {
    ::close(slave_);
    slave_ = -1;
  }
  const std::string& path() const { return path_; }

 private:
  int master_ = -1;
  int slave_ = -1;
  std::string path_;
};

template <class Pred>
bool eventually(Pred&& p) {
  for (int i = 0; i < 300; ++i) {
    if (p()) {
      return true;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  return false;
}

TEST(OpenGlovesGlove, ReadsAnEmulatedGloveThroughGarbageAndSendsForceFeedback) {
  Emulator emu;
  SteadyClock clock;
  OpenGlovesGlove glove(clock, {.port = emu.path()});
  ASSERT_TRUE(eventually([&] { return glove.connected(); }));
  emu.release_slave();
  // Garbage, an out-of-range line, an unknown key, a line split in two writes.
  emu.send("\x07\x1b[garbage\n");
  emu.send("A2000B10\n");
  emu.send("A0B1023C1023D1023E1023Z5(AB)512");
  std::this_thread::sleep_for(std::chrono::milliseconds(30));
  emu.send("J\n");
  GloveSample s;
  ASSERT_TRUE(eventually([&] { return glove.glove().read(s); }));
  EXPECT_NEAR(s.angles_rad[kIndexPip], 1.6, 1e-9);  // index fully curled
  EXPECT_NEAR(s.angles_rad[kThumbMcp], 0.0, 1e-9);
  EXPECT_EQ(s.raw[kIndexPip], 1023.0);
  ButtonSample b;
  ASSERT_TRUE(glove.buttons().read(b));
  EXPECT_EQ(b.pressed, kButtonA);
  const auto st = glove.stats();
  EXPECT_EQ(st.samples, 1U);
  EXPECT_GE(st.rejected_lines, 1U);  // the out-of-range line
  EXPECT_GE(st.unknown_keys, 1U);
  // Pointing: only the index is extended.
  emu.send("A600B0C1023D1023E1023\n");
  ASSERT_TRUE(eventually([&] { return glove.glove().read(s) && s.angles_rad[kIndexPip] < 0.01; }));
  // Force feedback: 2.5 N of a 5 N full scale on the index.
  FingerForces pull{};
  pull[1] = 2.5;
  ASSERT_TRUE(glove.finger_force().write(pull, clock.now_ns()));
  std::string got;
  ASSERT_TRUE(eventually([&] {
    got += emu.receive();
    return got.find("A0B500C0D0E0\n") != std::string::npos;
  })) << got;
  // The port vanishes mid-stream: the glove reports disconnected and refuses forces.
  emu.send("A1B2");
  emu.close_master();
  ASSERT_TRUE(eventually([&] { return !glove.connected(); }));
  EXPECT_FALSE(glove.glove().read(s));
  EXPECT_FALSE(glove.finger_force().write(pull, clock.now_ns()));
  EXPECT_GE(glove.stats().disconnects, 1U);
}

TEST(OpenGlovesGlove, AMissingPortIsDisconnectedNotAnError) {
  SteadyClock clock;
  OpenGlovesGlove glove(clock, {.port = "/dev/sculptbench-no-such-port"});
  std::this_thread::sleep_for(std::chrono::milliseconds(50));
  EXPECT_FALSE(glove.connected());
  GloveSample s;
  EXPECT_FALSE(glove.glove().read(s));
  EXPECT_THROW(OpenGlovesGlove(clock, {.port = ""}), std::invalid_argument);
}

}  // namespace
}  // namespace sb::haptics::opengloves
