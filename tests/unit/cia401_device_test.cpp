#include "abcd/canopen/cia401_device.hpp"

#include <gtest/gtest.h>

#include <cstdint>
#include <string>
#include <vector>

namespace abcd::canopen {
namespace {

using Bytes = std::vector<std::uint8_t>;
constexpr NodeId kNode = 1;

can::Frame frame(std::uint32_t id, const Bytes& data) {
  can::Frame f;
  f.id = id;
  f.length = static_cast<std::uint8_t>(data.size());
  std::copy(data.begin(), data.end(), f.data.begin());
  return f;
}

can::Frame nmt(NmtCommand command, NodeId target = kNode) {
  return frame(0x000, {static_cast<std::uint8_t>(command), target});
}

Bytes bytes(const can::Frame& f) {
  return {f.data.begin(), f.data.begin() + f.length};
}

struct Sent {
  Seconds t;
  can::Frame frame;
};

class Cia401DeviceTest : public ::testing::Test {
 protected:
  Cia401DeviceTest() : device_(Cia401Options{}) {}

  void SetUp() override {
    device_.power_on(0.0);
    const auto boot = device_.take_outgoing();
    ASSERT_EQ(boot.size(), 1U);
  }

  // Hands a frame at t and returns what the device answers right then.
  std::vector<can::Frame> send(Seconds t, const can::Frame& f) {
    device_.on_frame(t, f);
    return device_.take_outgoing();
  }

  // One SDO request, one answer (or none), checked to come from the server's identifier.
  Bytes sdo(Seconds t, const Bytes& request) {
    const auto answers = send(t, frame(0x601, request));
    if (answers.empty()) return {};
    EXPECT_EQ(answers.size(), 1U);
    EXPECT_EQ(answers.front().id, 0x581U);
    return bytes(answers.front());
  }

  void expect_download_ok(Seconds t, const Bytes& request) {
    const Bytes answer = sdo(t, request);
    EXPECT_EQ(answer, (Bytes{0x60, request[1], request[2], request[3], 0, 0, 0, 0}));
  }

  // Runs the device's own wake-ups until `until`, collecting what it sends.
  std::vector<Sent> run_until(Seconds until) {
    std::vector<Sent> sent;
    while (device_.next_wakeup() <= until) {
      const Seconds t = device_.next_wakeup();
      device_.on_timer(t);
      for (const auto& f : device_.take_outgoing()) sent.push_back({t, f});
    }
    device_.on_timer(until);
    for (const auto& f : device_.take_outgoing()) sent.push_back({until, f});
    return sent;
  }

  void start(Seconds t) {
    const auto first = send(t, nmt(NmtCommand::kStart));
    ASSERT_EQ(first.size(), 1U);
    EXPECT_EQ(first.front().id, 0x181U);
  }

  Cia401Device device_;
};

can::Frame rpdo2(const Bytes& data) {
  return frame(0x301, data);
}

TEST(Cia401Device, BootUpIsOneZeroByteOn0x700PlusNodeAndThenPreOperational) {
  Cia401Options options;
  options.node_id = 5;
  Cia401Device device(options);
  EXPECT_EQ(device.next_wakeup(), kNever);
  device.on_frame(0.0, nmt(NmtCommand::kStart, 5));
  EXPECT_TRUE(device.take_outgoing().empty()) << "unpowered";
  device.power_on(1.0);
  const auto sent = device.take_outgoing();
  ASSERT_EQ(sent.size(), 1U);
  EXPECT_EQ(sent[0].id, 0x705U);
  EXPECT_FALSE(sent[0].extended);
  EXPECT_EQ(bytes(sent[0]), Bytes{0x00});
  EXPECT_EQ(device.state(), NmtState::kPreOperational);
  EXPECT_EQ(device.next_wakeup(), kNever) << "no heartbeat, no PDO out of the box";
}

TEST_F(Cia401DeviceTest, NoPdoInPreOperational) {
  device_.set_digital_inputs(0.5, cia401_input::kLowerSwitch);
  EXPECT_TRUE(device_.take_outgoing().empty());
  EXPECT_TRUE(send(1.0, rpdo2({0x10, 0x27, 0, 0, 0, 0, 0, 0})).empty());
  EXPECT_EQ(device_.analog_output(0), 0) << "RPDO2 is taken only in operational";
  EXPECT_TRUE(run_until(60.0).empty());
}

TEST_F(Cia401DeviceTest, StartSendsTpdo1WithTheInputsAtOnce) {
  device_.set_digital_inputs(0.5, cia401_input::kLowerSwitch | cia401_input::kLowAlarm);
  const auto sent = send(1.0, nmt(NmtCommand::kStart));
  ASSERT_EQ(sent.size(), 1U);
  EXPECT_EQ(sent[0].id, 0x181U);
  EXPECT_EQ(bytes(sent[0]), Bytes{0x09});
  EXPECT_EQ(device_.state(), NmtState::kOperational);
}

TEST_F(Cia401DeviceTest, EventDrivenTpdo1OnlyOnAChange) {
  start(0.0);
  EXPECT_TRUE(run_until(30.0).empty()) << "transmission type 255, no event timer";
  device_.set_digital_inputs(30.0, cia401_input::kLowerSwitch);
  auto sent = device_.take_outgoing();
  ASSERT_EQ(sent.size(), 1U);
  EXPECT_EQ(bytes(sent[0]), Bytes{0x01});
  device_.set_digital_inputs(31.0, cia401_input::kLowerSwitch);
  EXPECT_TRUE(device_.take_outgoing().empty()) << "no change, no TPDO";
  device_.set_digital_inputs(32.0, cia401_input::kLowerSwitch | cia401_input::kUpperSwitch);
  sent = device_.take_outgoing();
  ASSERT_EQ(sent.size(), 1U);
  EXPECT_EQ(bytes(sent[0]), Bytes{0x03});
}

TEST_F(Cia401DeviceTest, EventTimerWrittenBySdoRepeatsTpdo1) {
  expect_download_ok(0.0, {0x2B, 0x00, 0x18, 0x05, 0x64, 0x00, 0x00, 0x00});  // 100 ms
  EXPECT_EQ(sdo(0.0, {0x40, 0x00, 0x18, 0x05, 0, 0, 0, 0}),
            (Bytes{0x4B, 0x00, 0x18, 0x05, 0x64, 0x00, 0x00, 0x00}));
  EXPECT_TRUE(run_until(5.0).empty()) << "the event timer runs only in operational";
  start(5.0);
  auto sent = run_until(5.25);
  device_.set_digital_inputs(5.25, cia401_input::kUpperSwitch);
  for (const auto& f : device_.take_outgoing()) sent.push_back({5.25, f});
  const auto later = run_until(6.0);
  sent.insert(sent.end(), later.begin(), later.end());
  // After the start's: 5.1, 5.2, 5.25 (the change restarts the timer), 5.35 ... 5.95.
  ASSERT_EQ(sent.size(), 10U);
  for (const auto& s : sent) EXPECT_EQ(s.frame.id, 0x181U);
  EXPECT_NEAR(sent[0].t, 5.1, 1e-9);
  EXPECT_NEAR(sent[1].t, 5.2, 1e-9);
  EXPECT_NEAR(sent[2].t, 5.25, 1e-9);
  EXPECT_NEAR(sent[3].t, 5.35, 1e-9);
  EXPECT_NEAR(sent[9].t, 5.95, 1e-9);
  EXPECT_EQ(bytes(sent[1].frame), Bytes{0x00});
  EXPECT_EQ(bytes(sent.back().frame), Bytes{0x02});
}

TEST_F(Cia401DeviceTest, InhibitTimeDelaysAChangeAndIsOnlyWritableWhileThePdoIsInvalid) {
  EXPECT_EQ(sdo(0.0, {0x2B, 0x00, 0x18, 0x03, 0xE8, 0x03, 0, 0}),
            (Bytes{0x80, 0x00, 0x18, 0x03, 0x30, 0x00, 0x09, 0x06}));
  expect_download_ok(0.0, {0x23, 0x00, 0x18, 0x01, 0x81, 0x01, 0x00, 0x80});  // invalid
  expect_download_ok(0.0, {0x2B, 0x00, 0x18, 0x03, 0xE8, 0x03, 0, 0});        // 100 ms
  expect_download_ok(0.0, {0x23, 0x00, 0x18, 0x01, 0x81, 0x01, 0x00, 0x00});  // valid
  start(1.0);
  device_.set_digital_inputs(1.01, cia401_input::kLowerSwitch);
  device_.set_digital_inputs(1.02, cia401_input::kLowerSwitch | cia401_input::kUpperSwitch);
  EXPECT_TRUE(device_.take_outgoing().empty());
  const auto sent = run_until(2.0);
  ASSERT_EQ(sent.size(), 1U);
  EXPECT_NEAR(sent[0].t, 1.1, 1e-9);
  EXPECT_EQ(bytes(sent[0].frame), Bytes{0x03}) << "the latest inputs";
}

TEST_F(Cia401DeviceTest, SegmentedUploadOfTheDeviceName) {
  const std::string name = Cia401Options{}.device_name;
  ASSERT_GT(name.size(), 7U) << "more than one segment";
  Bytes answer = sdo(0.0, {0x40, 0x08, 0x10, 0x00, 0, 0, 0, 0});
  EXPECT_EQ(answer,
            (Bytes{0x41, 0x08, 0x10, 0x00, static_cast<std::uint8_t>(name.size()), 0, 0, 0}));
  std::string received;
  std::uint8_t toggle = 0;
  for (int segment = 0; segment < 10; ++segment) {
    answer = sdo(0.1, {static_cast<std::uint8_t>(0x60 | toggle), 0, 0, 0, 0, 0, 0, 0});
    ASSERT_EQ(answer.size(), 8U);
    EXPECT_EQ(answer[0] & 0xE0, 0x00) << "scs 0";
    EXPECT_EQ(answer[0] & 0x10, toggle);
    const std::size_t unused = (answer[0] >> 1U) & 0x07U;
    received.append(answer.begin() + 1, answer.begin() + 8 - static_cast<std::ptrdiff_t>(unused));
    for (std::size_t i = 8 - unused; i < 8; ++i) EXPECT_EQ(answer[i], 0) << "padding";
    toggle ^= 0x10;
    if ((answer[0] & 0x01) != 0) break;
  }
  EXPECT_EQ(received, name);
  EXPECT_EQ(device_.next_wakeup(), kNever) << "the transfer is over";
}

TEST_F(Cia401DeviceTest, UploadOfANumericIsExpeditedWithItsSize) {
  EXPECT_EQ(sdo(0.0, {0x40, 0x00, 0x10, 0x00, 0, 0, 0, 0}),
            (Bytes{0x43, 0x00, 0x10, 0x00, 0x91, 0x01, 0x0B, 0x00}));
  EXPECT_EQ(sdo(0.0, {0x40, 0x29, 0x10, 0x01, 0, 0, 0, 0}),
            (Bytes{0x4F, 0x29, 0x10, 0x01, 0x00, 0, 0, 0}));
  EXPECT_EQ(sdo(0.0, {0x40, 0x01, 0x14, 0x02, 0, 0, 0, 0}),
            (Bytes{0x4F, 0x01, 0x14, 0x02, 0xFF, 0, 0, 0}));
  EXPECT_EQ(sdo(0.0, {0x40, 0x01, 0x14, 0x01, 0, 0, 0, 0}),
            (Bytes{0x43, 0x01, 0x14, 0x01, 0x01, 0x03, 0x00, 0x00}));
  EXPECT_EQ(sdo(0.0, {0x40, 0x01, 0x16, 0x03, 0, 0, 0, 0}),
            (Bytes{0x43, 0x01, 0x16, 0x03, 0x10, 0x03, 0x11, 0x64}));
  EXPECT_EQ(sdo(0.0, {0x40, 0x00, 0x1A, 0x01, 0, 0, 0, 0}),
            (Bytes{0x43, 0x00, 0x1A, 0x01, 0x08, 0x01, 0x00, 0x60}));
  EXPECT_EQ(sdo(0.0, {0x40, 0x43, 0x64, 0x04, 0, 0, 0, 0}),
            (Bytes{0x4F, 0x43, 0x64, 0x04, 0x01, 0, 0, 0}));
}

struct AbortCase {
  const char* what;
  Bytes request;
  std::uint32_t code;
};

class Cia401AbortTest : public Cia401DeviceTest, public ::testing::WithParamInterface<AbortCase> {};

TEST_P(Cia401AbortTest, AnswersWithTheAbortCodeOfCia301) {
  const AbortCase& c = GetParam();
  const Bytes answer = sdo(0.0, c.request);
  EXPECT_EQ(
      answer,
      (Bytes{0x80, c.request[1], c.request[2], c.request[3], static_cast<std::uint8_t>(c.code),
             static_cast<std::uint8_t>(c.code >> 8U), static_cast<std::uint8_t>(c.code >> 16U),
             static_cast<std::uint8_t>(c.code >> 24U)}))
      << c.what;
  EXPECT_EQ(device_.next_wakeup(), kNever) << "no transfer left open";
}

INSTANTIATE_TEST_SUITE_P(
    Refusals, Cia401AbortTest,
    ::testing::Values(
        AbortCase{"write the device type", {0x23, 0x00, 0x10, 0x00, 1, 2, 3, 4}, 0x06010002},
        AbortCase{"write the identity", {0x23, 0x18, 0x10, 0x01, 1, 2, 3, 4}, 0x06010002},
        AbortCase{"segmented write of the name", {0x21, 0x08, 0x10, 0x00, 9, 0, 0, 0}, 0x06010002},
        AbortCase{"read an unknown object", {0x40, 0x00, 0x20, 0x00, 0, 0, 0, 0}, 0x06020000},
        AbortCase{"write an unknown object", {0x2F, 0x00, 0x20, 0x00, 1, 0, 0, 0}, 0x06020000},
        AbortCase{"read an unknown subindex", {0x40, 0x18, 0x10, 0x09, 0, 0, 0, 0}, 0x06090011},
        AbortCase{"u16 written with 4 bytes", {0x23, 0x17, 0x10, 0x00, 1, 0, 0, 0}, 0x06070012},
        AbortCase{"u16 written with 1 byte", {0x2F, 0x17, 0x10, 0x00, 1, 0, 0, 0}, 0x06070013},
        AbortCase{"segmented u16 of 3 bytes", {0x21, 0x17, 0x10, 0x00, 3, 0, 0, 0}, 0x06070012},
        AbortCase{"error behaviour 3", {0x2F, 0x29, 0x10, 0x01, 3, 0, 0, 0}, 0x06090031},
        AbortCase{"error mode 2", {0x2F, 0x43, 0x64, 0x01, 2, 0, 0, 0}, 0x06090031},
        AbortCase{"synchronous TPDO", {0x2F, 0x00, 0x18, 0x02, 1, 0, 0, 0}, 0x06090030},
        AbortCase{
            "new COB-ID of a valid PDO", {0x23, 0x00, 0x18, 0x01, 0x82, 0x01, 0, 0}, 0x06090030},
        AbortCase{"29-bit COB-ID", {0x23, 0x00, 0x18, 0x01, 0x81, 0x01, 0, 0xA0}, 0x06090030},
        AbortCase{"map a valid RPDO", {0x2F, 0x01, 0x16, 0x00, 0, 0, 0, 0}, 0x06010000},
        AbortCase{"store without the signature", {0x23, 0x10, 0x10, 0x01, 1, 0, 0, 0}, 0x08000020},
        AbortCase{"block download", {0xC2, 0x00, 0x18, 0x05, 0, 0, 0, 0}, 0x05040001},
        AbortCase{"a segment with no transfer", {0x60, 0, 0, 0, 0, 0, 0, 0}, 0x05040001}));

TEST_F(Cia401DeviceTest, SegmentedDownloadWithToggleAndSize) {
  expect_download_ok(0.0, {0x21, 0x17, 0x10, 0x00, 0x02, 0, 0, 0});
  // t 0, 5 bytes unused, last segment: 1000 ms.
  EXPECT_EQ(sdo(0.0, {0x0B, 0xE8, 0x03, 0, 0, 0, 0, 0}), (Bytes{0x20, 0, 0, 0, 0, 0, 0, 0}));
  EXPECT_EQ(sdo(0.0, {0x40, 0x17, 0x10, 0x00, 0, 0, 0, 0}),
            (Bytes{0x4B, 0x17, 0x10, 0x00, 0xE8, 0x03, 0, 0}));
}

TEST_F(Cia401DeviceTest, SegmentedDownloadAbortsAWrongToggle) {
  expect_download_ok(0.0, {0x21, 0x17, 0x10, 0x00, 0x02, 0, 0, 0});
  EXPECT_EQ(sdo(0.0, {0x1B, 0xE8, 0x03, 0, 0, 0, 0, 0}),
            (Bytes{0x80, 0x17, 0x10, 0x00, 0x00, 0x00, 0x03, 0x05}));
  EXPECT_EQ(sdo(0.0, {0x40, 0x17, 0x10, 0x00, 0, 0, 0, 0}),
            (Bytes{0x4B, 0x17, 0x10, 0x00, 0, 0, 0, 0}))
      << "nothing written";
}

TEST_F(Cia401DeviceTest, ASilentClientIsAbortedAfterOneSecond) {
  EXPECT_EQ(sdo(2.0, {0x40, 0x08, 0x10, 0x00, 0, 0, 0, 0})[0], 0x41);
  EXPECT_EQ(sdo(2.5, {0x60, 0, 0, 0, 0, 0, 0, 0})[0], 0x00) << "first segment, t 0, more";
  EXPECT_DOUBLE_EQ(device_.next_wakeup(), 3.5);
  const auto sent = run_until(10.0);
  ASSERT_EQ(sent.size(), 1U);
  EXPECT_DOUBLE_EQ(sent[0].t, 3.5);
  EXPECT_EQ(sent[0].frame.id, 0x581U);
  EXPECT_EQ(bytes(sent[0].frame), (Bytes{0x80, 0x08, 0x10, 0x00, 0x00, 0x00, 0x04, 0x05}));
  EXPECT_EQ(sdo(10.0, {0x70, 0, 0, 0, 0, 0, 0, 0})[4], 0x01) << "no transfer: 0x05040001";
}

TEST_F(Cia401DeviceTest, AClientAbortEndsTheTransferSilently) {
  EXPECT_EQ(sdo(0.0, {0x40, 0x08, 0x10, 0x00, 0, 0, 0, 0})[0], 0x41);
  EXPECT_TRUE(sdo(0.1, {0x80, 0x08, 0x10, 0x00, 0x00, 0x00, 0x04, 0x05}).empty());
  EXPECT_EQ(device_.next_wakeup(), kNever);
  EXPECT_TRUE(run_until(5.0).empty());
}

TEST_F(Cia401DeviceTest, ShortSdoFramesAreIgnored) {
  EXPECT_TRUE(send(0.0, frame(0x601, {0x40, 0x00, 0x10, 0x00})).empty());
}

TEST_F(Cia401DeviceTest, ShortRpdo2IsALengthErrorAndChangesNoOutput) {
  start(0.0);
  const auto sent = send(0.1, rpdo2({0x10, 0x27}));
  ASSERT_EQ(sent.size(), 1U);
  EXPECT_EQ(sent[0].id, 0x081U);
  // 0x8210 LE, error register generic + communication, RPDO 2, received 2, mapped 8.
  EXPECT_EQ(bytes(sent[0]), (Bytes{0x10, 0x82, 0x11, 0x02, 0x02, 0x08, 0x00, 0x00}));
  EXPECT_EQ(device_.analog_output(0), 0);
  EXPECT_EQ(device_.error_register(), 0x11);
  EXPECT_TRUE(send(0.2, rpdo2({0x10, 0x27})).empty()) << "one EMCY per error, not per frame";
  EXPECT_EQ(device_.state(), NmtState::kOperational);
}

TEST_F(Cia401DeviceTest, FullRpdo2SetsAllFourOutputsAndResetsAnEarlierLengthError) {
  start(0.0);
  (void)send(0.1, rpdo2({0x10, 0x27}));
  const auto sent = send(0.2, rpdo2({0x10, 0x27, 0xFF, 0xFF, 0x00, 0x80, 0xFF, 0x7F}));
  ASSERT_EQ(sent.size(), 1U);
  EXPECT_EQ(sent[0].id, 0x081U);
  EXPECT_EQ(bytes(sent[0]), (Bytes{0x00, 0x00, 0x00, 0, 0, 0, 0, 0})) << "error reset";
  EXPECT_EQ(device_.analog_outputs(), (std::array<std::int16_t, 4>{10000, -1, -32768, 32767}));
  EXPECT_EQ(device_.error_register(), 0);
}

TEST_F(Cia401DeviceTest, LongRpdo2UsesTheMappedBytesAndReportsTheExcess) {
  expect_download_ok(0.0, {0x23, 0x01, 0x14, 0x01, 0x01, 0x03, 0x00, 0x80});
  expect_download_ok(0.0, {0x2F, 0x01, 0x16, 0x00, 0x00, 0, 0, 0});
  expect_download_ok(0.0, {0x2F, 0x01, 0x16, 0x00, 0x01, 0, 0, 0});  // 0x6411 sub 1 only
  expect_download_ok(0.0, {0x23, 0x01, 0x14, 0x01, 0x01, 0x03, 0x00, 0x00});
  start(0.0);
  EXPECT_TRUE(send(0.1, rpdo2({0xE8, 0x03})).empty());
  EXPECT_EQ(device_.analog_output(0), 1000);
  const auto sent = send(0.2, rpdo2({0xD0, 0x07, 0x01, 0x00}));
  ASSERT_EQ(sent.size(), 1U);
  EXPECT_EQ(bytes(sent[0]), (Bytes{0x20, 0x82, 0x11, 0x02, 0x04, 0x02, 0x00, 0x00}));
  EXPECT_EQ(device_.analog_output(0), 2000);
  EXPECT_EQ(device_.analog_output(1), 0);
}

TEST_F(Cia401DeviceTest, MappingChecksTheObjectAndTheLength) {
  expect_download_ok(0.0, {0x23, 0x01, 0x14, 0x01, 0x01, 0x03, 0x00, 0x80});
  EXPECT_EQ(sdo(0.0, {0x23, 0x01, 0x16, 0x01, 0x10, 0x01, 0x11, 0x64})[0], 0x80)
      << "an entry while subindex 0 is not 0";
  expect_download_ok(0.0, {0x2F, 0x01, 0x16, 0x00, 0x00, 0, 0, 0});
  EXPECT_EQ(sdo(0.0, {0x23, 0x01, 0x16, 0x01, 0x08, 0x01, 0x11, 0x64}),
            (Bytes{0x80, 0x01, 0x16, 0x01, 0x41, 0x00, 0x04, 0x06}))
      << "8 bits of a 16-bit object";
  EXPECT_EQ(sdo(0.0, {0x23, 0x01, 0x16, 0x01, 0x08, 0x01, 0x00, 0x60}),
            (Bytes{0x80, 0x01, 0x16, 0x01, 0x41, 0x00, 0x04, 0x06}))
      << "a read-only input into an RPDO";
  for (std::uint8_t sub = 5; sub <= 8; ++sub) {
    expect_download_ok(0.0, {0x23, 0x01, 0x16, sub, 0x10, 0x01, 0x11, 0x64});
  }
  EXPECT_EQ(sdo(0.0, {0x2F, 0x01, 0x16, 0x00, 0x08, 0, 0, 0}),
            (Bytes{0x80, 0x01, 0x16, 0x00, 0x42, 0x00, 0x04, 0x06}))
      << "128 bits";
  EXPECT_EQ(sdo(0.0, {0x2F, 0x01, 0x16, 0x00, 0x09, 0, 0, 0})[4], 0x31) << "9 objects";
  expect_download_ok(0.0, {0x2F, 0x01, 0x16, 0x00, 0x04, 0, 0, 0});
}

class Cia401DeadlineTest : public Cia401DeviceTest {
 protected:
  void SetUp() override {
    Cia401DeviceTest::SetUp();
    expect_download_ok(0.0, {0x2B, 0x01, 0x14, 0x05, 0xF4, 0x01, 0, 0});  // 500 ms
    expect_download_ok(0.0, {0x23, 0x44, 0x64, 0x01, 0xD2, 0x04, 0, 0});  // error value 1234
    expect_download_ok(0.0, {0x2F, 0x43, 0x64, 0x02, 0x00, 0, 0, 0});     // ch 2 keeps
    start(0.0);
  }
};

TEST_F(Cia401DeadlineTest, StartsWithTheFirstRpdo) {
  EXPECT_TRUE(run_until(10.0).empty());
  EXPECT_EQ(device_.state(), NmtState::kOperational);
}

TEST_F(Cia401DeadlineTest, ElapsedRaisesEmcyAppliesTheErrorValueAndGoesPreOperational) {
  const Bytes outputs{0x10, 0x27, 0x20, 0x4E, 0x30, 0x75, 0x01, 0x00};
  EXPECT_TRUE(send(10.0, rpdo2(outputs)).empty());
  EXPECT_TRUE(send(10.4, rpdo2(outputs)).empty());
  EXPECT_DOUBLE_EQ(device_.next_wakeup(), 10.9);
  const auto sent = run_until(20.0);
  ASSERT_EQ(sent.size(), 1U);
  EXPECT_DOUBLE_EQ(sent[0].t, 10.9);
  EXPECT_EQ(sent[0].frame.id, 0x081U);
  EXPECT_EQ(bytes(sent[0].frame), (Bytes{0x50, 0x82, 0x11, 0x02, 0x00, 0x00, 0x00, 0x00}));
  EXPECT_EQ(device_.analog_outputs(), (std::array<std::int16_t, 4>{1234, 20000, 0, 0}));
  EXPECT_EQ(device_.state(), NmtState::kPreOperational);
  EXPECT_TRUE(send(20.0, rpdo2(outputs)).empty()) << "pre-operational: RPDO2 ignored";
  // Started again, the next RPDO2 ends the error.
  (void)send(21.0, nmt(NmtCommand::kStart));
  const auto reset = send(21.1, rpdo2(outputs));
  ASSERT_EQ(reset.size(), 1U);
  EXPECT_EQ(bytes(reset[0]), (Bytes{0x00, 0x00, 0x00, 0, 0, 0, 0, 0}));
  EXPECT_EQ(device_.analog_output(0), 10000);
}

TEST_F(Cia401DeviceTest, Rpdo1SetsTheDigitalOutputsByteOnlyInOperational) {
  EXPECT_TRUE(send(1.0, frame(0x201, {0x05})).empty());
  EXPECT_EQ(device_.digital_outputs(), 0) << "pre-operational: RPDO1 ignored";
  start(2.0);
  EXPECT_TRUE(send(3.0, frame(0x201, {0x05})).empty());
  EXPECT_EQ(device_.digital_outputs(), 0x05);
  // One byte mapped: an empty RPDO1 is a length error and changes nothing.
  const auto short_one = send(4.0, frame(0x201, {}));
  ASSERT_EQ(short_one.size(), 1U);
  EXPECT_EQ(bytes(short_one[0]), (Bytes{0x10, 0x82, 0x11, 0x01, 0x00, 0x01, 0x00, 0x00}));
  EXPECT_EQ(device_.digital_outputs(), 0x05);
  EXPECT_EQ(sdo(5.0, {0x40, 0x00, 0x16, 0x01, 0, 0, 0, 0}),
            (Bytes{0x43, 0x00, 0x16, 0x01, 0x08, 0x01, 0x00, 0x62}));
}

TEST_F(Cia401DeadlineTest, TheDigitalOutputsTakeTheirErrorValueBitByBit) {
  expect_download_ok(0.0, {0x2F, 0x06, 0x62, 0x01, 0x0F, 0, 0, 0});  // bits 0-3 take it
  expect_download_ok(0.0, {0x2F, 0x07, 0x62, 0x01, 0x02, 0, 0, 0});  // bit 1 on, the rest off
  EXPECT_TRUE(send(10.0, frame(0x201, {0xF1})).empty());
  EXPECT_TRUE(send(10.0, rpdo2({0x10, 0x27, 0, 0, 0, 0, 0, 0})).empty());
  (void)run_until(20.0);  // RPDO2's deadline elapses at 10.5
  EXPECT_EQ(device_.digital_outputs(), 0xF2);
}

TEST_F(Cia401DeadlineTest, ErrorBehaviourOneKeepsTheStateAndTwoStops) {
  expect_download_ok(1.0, {0x2F, 0x29, 0x10, 0x01, 0x01, 0, 0, 0});
  (void)send(2.0, rpdo2({0, 0, 0, 0, 0, 0, 0, 0}));
  EXPECT_EQ(run_until(3.0).size(), 1U);
  EXPECT_EQ(device_.state(), NmtState::kOperational);
  expect_download_ok(3.0, {0x2F, 0x29, 0x10, 0x01, 0x02, 0, 0, 0});
  (void)send(4.0, rpdo2({0, 0, 0, 0, 0, 0, 0, 0}));
  EXPECT_EQ(run_until(5.0).size(), 1U) << "the new timeout's EMCY";
  EXPECT_EQ(device_.state(), NmtState::kStopped);
}

TEST_F(Cia401DeviceTest, HeartbeatEvery0x1017MillisecondsWithTheState) {
  expect_download_ok(1.0, {0x2B, 0x17, 0x10, 0x00, 0xC8, 0x00, 0, 0});  // 200 ms
  auto sent = run_until(2.1);
  ASSERT_EQ(sent.size(), 5U);
  for (std::size_t i = 0; i < sent.size(); ++i) {
    EXPECT_NEAR(sent[i].t, 1.2 + 0.2 * static_cast<double>(i), 1e-9);
    EXPECT_EQ(sent[i].frame.id, 0x701U);
    EXPECT_EQ(bytes(sent[i].frame), Bytes{0x7F});
  }
  start(2.1);
  sent = run_until(2.3);
  ASSERT_EQ(sent.size(), 1U);
  EXPECT_EQ(bytes(sent[0].frame), Bytes{0x05});
  (void)send(2.3, nmt(NmtCommand::kStop));
  sent = run_until(2.5);
  ASSERT_EQ(sent.size(), 1U);
  EXPECT_EQ(bytes(sent[0].frame), Bytes{0x04}) << "the heartbeat goes on in stopped";
}

TEST_F(Cia401DeviceTest, StoppedAnswersNoSdoAndSendsNoPdo) {
  start(0.0);
  EXPECT_TRUE(send(1.0, nmt(NmtCommand::kStop)).empty());
  EXPECT_EQ(device_.state(), NmtState::kStopped);
  EXPECT_TRUE(sdo(1.1, {0x40, 0x00, 0x10, 0x00, 0, 0, 0, 0}).empty());
  device_.set_digital_inputs(1.2, cia401_input::kLowerSwitch);
  EXPECT_TRUE(device_.take_outgoing().empty());
  EXPECT_TRUE(send(1.3, rpdo2({0, 0, 0, 0, 0, 0, 0, 0})).empty());
  EXPECT_TRUE(send(1.4, nmt(NmtCommand::kEnterPreOperational)).empty());
  EXPECT_EQ(sdo(1.5, {0x40, 0x00, 0x10, 0x00, 0, 0, 0, 0})[0], 0x43);
}

TEST_F(Cia401DeviceTest, ResetNodeSendsBootUpAndRestoresEveryDefault) {
  expect_download_ok(0.0, {0x2B, 0x17, 0x10, 0x00, 0x64, 0x00, 0, 0});
  expect_download_ok(0.0, {0x2B, 0x00, 0x18, 0x05, 0x64, 0x00, 0, 0});
  start(0.0);
  (void)send(0.05, rpdo2({0x10, 0x27, 0, 0, 0, 0, 0, 0}));
  const auto sent = send(0.06, nmt(NmtCommand::kResetNode));
  ASSERT_EQ(sent.size(), 1U);
  EXPECT_EQ(sent[0].id, 0x701U);
  EXPECT_EQ(bytes(sent[0]), Bytes{0x00});
  EXPECT_EQ(device_.state(), NmtState::kPreOperational);
  EXPECT_EQ(device_.analog_output(0), 0);
  EXPECT_EQ(sdo(0.1, {0x40, 0x17, 0x10, 0x00, 0, 0, 0, 0}),
            (Bytes{0x4B, 0x17, 0x10, 0x00, 0, 0, 0, 0}));
  EXPECT_EQ(sdo(0.1, {0x40, 0x00, 0x18, 0x05, 0, 0, 0, 0}),
            (Bytes{0x4B, 0x00, 0x18, 0x05, 0, 0, 0, 0}));
  EXPECT_TRUE(run_until(10.0).empty());
}

TEST_F(Cia401DeviceTest, ResetCommunicationKeepsTheApplicationObjects) {
  expect_download_ok(0.0, {0x2B, 0x17, 0x10, 0x00, 0x64, 0x00, 0, 0});
  start(0.0);
  (void)send(0.05, rpdo2({0x10, 0x27, 0, 0, 0, 0, 0, 0}));
  const auto sent = send(0.06, nmt(NmtCommand::kResetCommunication, 0));
  ASSERT_EQ(sent.size(), 1U);
  EXPECT_EQ(bytes(sent[0]), Bytes{0x00});
  EXPECT_EQ(device_.analog_output(0), 10000);
  EXPECT_EQ(sdo(0.1, {0x40, 0x17, 0x10, 0x00, 0, 0, 0, 0})[4], 0x00);
}

TEST_F(Cia401DeviceTest, NmtForAnotherNodeIsIgnoredAndForAllIsObeyed) {
  EXPECT_TRUE(send(0.0, nmt(NmtCommand::kStart, 2)).empty());
  EXPECT_TRUE(send(0.0, nmt(NmtCommand::kResetNode, 2)).empty());
  EXPECT_EQ(device_.state(), NmtState::kPreOperational);
  EXPECT_TRUE(send(0.0, frame(0x000, {0x01})).empty()) << "an NMT frame is 2 bytes";
  EXPECT_EQ(device_.state(), NmtState::kPreOperational);
  const auto sent = send(0.1, nmt(NmtCommand::kStart, 0));
  ASSERT_EQ(sent.size(), 1U);
  EXPECT_EQ(sent[0].id, 0x181U);
  EXPECT_EQ(device_.state(), NmtState::kOperational);
  EXPECT_TRUE(send(0.2, nmt(NmtCommand::kStart, 0)).empty()) << "already operational";
}

TEST_F(Cia401DeviceTest, PowerBlipLosesWhatWasNotStored) {
  expect_download_ok(0.0, {0x2B, 0x17, 0x10, 0x00, 0x64, 0x00, 0, 0});
  start(0.0);
  device_.set_digital_inputs(0.5, cia401_input::kLowerSwitch);
  (void)run_until(1.05);
  device_.power_on(1.05);
  const auto sent = device_.take_outgoing();
  ASSERT_EQ(sent.size(), 1U);
  EXPECT_EQ(bytes(sent[0]), Bytes{0x00});
  EXPECT_EQ(device_.state(), NmtState::kPreOperational);
  EXPECT_EQ(device_.next_wakeup(), kNever) << "no heartbeat any more";
  EXPECT_EQ(sdo(1.1, {0x40, 0x00, 0x60, 0x01, 0, 0, 0, 0}),
            (Bytes{0x4F, 0x00, 0x60, 0x01, 0x01, 0, 0, 0}))
      << "the inputs are the wires' state";
  EXPECT_EQ(device_.saves(), 0U);
}

TEST_F(Cia401DeviceTest, StoredParametersSurviveARebootUntilRestored) {
  expect_download_ok(0.0, {0x2B, 0x17, 0x10, 0x00, 0x64, 0x00, 0, 0});
  expect_download_ok(0.0, {0x23, 0x10, 0x10, 0x01, 's', 'a', 'v', 'e'});
  EXPECT_EQ(device_.saves(), 1U);
  EXPECT_EQ(sdo(0.0, {0x40, 0x10, 0x10, 0x01, 0, 0, 0, 0}),
            (Bytes{0x43, 0x10, 0x10, 0x01, 0x01, 0, 0, 0}));
  device_.power_on(1.0);
  (void)device_.take_outgoing();
  EXPECT_DOUBLE_EQ(device_.next_wakeup(), 1.1) << "the stored heartbeat";
  expect_download_ok(1.0, {0x23, 0x11, 0x10, 0x01, 'l', 'o', 'a', 'd'});
  device_.power_on(2.0);
  (void)device_.take_outgoing();
  EXPECT_EQ(device_.next_wakeup(), kNever);
  EXPECT_EQ(device_.saves(), 1U);
}

TEST_F(Cia401DeviceTest, RemoteRequestOfTpdo1IsAnsweredInOperational) {
  can::Frame request = frame(0x181, {});
  request.remote = true;
  EXPECT_TRUE(send(0.0, request).empty());
  start(0.0);
  device_.set_digital_inputs(0.1, cia401_input::kHighAlarm);
  (void)device_.take_outgoing();
  const auto sent = send(0.2, request);
  ASSERT_EQ(sent.size(), 1U);
  EXPECT_EQ(bytes(sent[0]), Bytes{0x04});
}

}  // namespace
}  // namespace abcd::canopen
