// The CAN layer against the real Linux CAN stack on vcan interfaces.
#include <linux/can.h>
#include <linux/can/error.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <net/if.h>
#include <array>
#include <cstdio>

#include <thread>

#include "abcd/can/interface_control.hpp"
#include "abcd/can/socket.hpp"
#include "vcan_support.hpp"

namespace abcd::can {
namespace {

using namespace std::chrono_literals;
using testing::receive_within;
using testing::shell;

class CanSocketOnVcan : public testing::VcanTest {};

std::chrono::nanoseconds realtime_now() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(
      std::chrono::system_clock::now().time_since_epoch());
}

TEST_F(CanSocketOnVcan, FramesFromCansendArriveWithKernelTimestamps) {
  CanSocket socket(bus(), {});
  const auto before = realtime_now();
  shell("cansend " + bus() + " 181#03");
  const auto after = realtime_now();
  const auto result = receive_within(socket, 2s);
  ASSERT_EQ(result.status, ReceiveStatus::kReceived);
  const Received& r = result.received;
  EXPECT_FALSE(r.is_error);
  EXPECT_EQ(r.frame.id, 0x181U);
  EXPECT_FALSE(r.frame.extended);
  ASSERT_EQ(r.frame.length, 1);
  EXPECT_EQ(r.frame.data[0], 0x03);
  EXPECT_GE(r.timestamp, before);
  EXPECT_LE(r.timestamp, after);
}

TEST_F(CanSocketOnVcan, FramesTheLayerSendsAppearInCandump) {
  FILE* dump = popen(("candump -L -n 1 -T 10000 " + bus()).c_str(), "r");
  ASSERT_NE(dump, nullptr);
  CanSocket socket(bus(), {});
  Frame frame;
  frame.id = 0x18ABCD01;
  frame.extended = true;
  frame.length = 3;
  frame.data = {0x10, 0x27, 0xFF};
  // Again every 100 ms until candump prints: nothing says when it has bound its socket (a
  // busy machine took longer than 500 ms), and a frame sent before is not its to see.
  pollfd printed{fileno(dump), POLLIN, 0};
  for (int tries = 0; tries < 90 && poll(&printed, 1, 0) == 0; ++tries) {
    ASSERT_EQ(socket.send(frame), SendStatus::kSent);
    (void)poll(&printed, 1, 100);
  }
  std::array<char, 256> line{};
  const bool got = fgets(line.data(), line.size(), dump) != nullptr;
  pclose(dump);
  ASSERT_TRUE(got);
  EXPECT_NE(std::string(line.data()).find(bus() + " 18ABCD01#1027FF"), std::string::npos)
      << line.data();
}

TEST_F(CanSocketOnVcan, ReceiveFiltersKeepOtherIdentifiersOut) {
  SocketOptions options;
  options.filters = {{0x181, false}, {0x18ABCE00, true}};
  CanSocket socket(bus(), options);
  shell("cansend " + bus() + " 182#01 && cansend " + bus() + " 00000181#02 && cansend " + bus() +
        " 181#03 && cansend " + bus() + " 18ABCE00#04");
  const auto first = receive_within(socket, 2s);
  ASSERT_EQ(first.status, ReceiveStatus::kReceived);
  EXPECT_EQ(first.received.frame.id, 0x181U);
  EXPECT_EQ(first.received.frame.data[0], 0x03);  // not 0x182, not the extended 0x181
  const auto second = receive_within(socket, 2s);
  ASSERT_EQ(second.status, ReceiveStatus::kReceived);
  EXPECT_EQ(second.received.frame.id, 0x18ABCE00U);
  EXPECT_TRUE(second.received.frame.extended);
  EXPECT_EQ(receive_within(socket, 200ms).status, ReceiveStatus::kNoFrame);
}

// The kernel refuses a CAN_RAW_FILTER longer than 512 entries (EINVAL): a daemon with that
// many identifiers still opens its socket and receives its frames, unfiltered.
TEST_F(CanSocketOnVcan, MoreFiltersThanTheKernelTakesStillReceiveEverythingWanted) {
  SocketOptions options;
  for (std::uint32_t i = 0; i <= kMaxKernelFilters; ++i) options.filters.push_back({0x100 + i});
  CanSocket socket(bus(), options);
  shell("cansend " + bus() + " 100#01 && cansend " + bus() + " 300#02");
  const auto first = receive_within(socket, 2s);
  ASSERT_EQ(first.status, ReceiveStatus::kReceived);
  EXPECT_EQ(first.received.frame.id, 0x100U);
  const auto second = receive_within(socket, 2s);
  ASSERT_EQ(second.status, ReceiveStatus::kReceived);
  EXPECT_EQ(second.received.frame.id, 0x300U);
}

TEST_F(CanSocketOnVcan, NoFrameYetIsAnOrdinaryResult) {
  CanSocket socket(bus(), {});
  EXPECT_EQ(socket.receive().status, ReceiveStatus::kNoFrame);
}

TEST_F(CanSocketOnVcan, DropCounterCountsAnOverrun) {
  SocketOptions small;
  small.receive_buffer_bytes = 1;  // the kernel rounds up to its minimum
  CanSocket slow(bus(), small);
  CanSocket sender(bus(), {});
  Frame frame;
  frame.id = 0x123;
  frame.length = 8;
  int sent = 0;
  int full = 0;
  while (sent < 2000) {
    const SendStatus status = sender.send(frame);
    if (status == SendStatus::kSent) {
      ++sent;
    } else {
      ASSERT_EQ(status, SendStatus::kQueueFull);
      ++full;
      std::this_thread::sleep_for(1ms);
    }
  }
  int received = 0;
  while (receive_within(slow, 200ms).status == ReceiveStatus::kReceived) ++received;
  EXPECT_GT(received, 0);
  // The kernel stamps its drop count on each frame it queues: the frames queued before the
  // overrun say 0, the next one after it carries the count.
  ASSERT_EQ(sender.send(frame), SendStatus::kSent);
  const auto after = receive_within(slow, 2s);
  ASSERT_EQ(after.status, ReceiveStatus::kReceived);
  EXPECT_GT(after.received.drops, 0U);
  EXPECT_EQ(static_cast<int>(after.received.drops) + received, sent)
      << "queue-full retries: " << full;
  EXPECT_EQ(slow.drops(), after.received.drops);
}

TEST_F(CanSocketOnVcan, CanFdFramesCarryUpToSixtyFourBytes) {
  SocketOptions options;
  options.fd = true;
  CanSocket socket(bus(), options);
  shell("cansend " + bus() + " 123##1112233445566778899AABBCC");
  const auto r = receive_within(socket, 2s);
  ASSERT_EQ(r.status, ReceiveStatus::kReceived);
  EXPECT_TRUE(r.received.frame.fd);
  EXPECT_EQ(r.received.frame.length, 12);
  EXPECT_EQ(r.received.frame.data[11], 0xCC);
}

TEST_F(CanSocketOnVcan, ErrorFramesAreDecoded) {
  CanSocket socket(bus(), {});
  // Inject what a controller would report: bus-off and error-passive.
  const int raw = ::socket(PF_CAN, SOCK_RAW, CAN_RAW);
  ASSERT_GE(raw, 0);
  sockaddr_can address{};
  address.can_family = AF_CAN;
  address.can_ifindex = static_cast<int>(if_nametoindex(bus().c_str()));
  ASSERT_EQ(bind(raw, reinterpret_cast<sockaddr*>(&address), sizeof address), 0);
  can_frame error{};
  error.can_id = CAN_ERR_FLAG | CAN_ERR_BUSOFF | CAN_ERR_CRTL;
  error.len = CAN_ERR_DLC;
  error.data[1] = CAN_ERR_CRTL_TX_PASSIVE;
  ASSERT_EQ(write(raw, &error, sizeof error), static_cast<ssize_t>(sizeof error));
  close(raw);
  const auto r = receive_within(socket, 2s);
  ASSERT_EQ(r.status, ReceiveStatus::kReceived);
  EXPECT_TRUE(r.received.is_error);
  EXPECT_TRUE(r.received.error.bus_off);
  EXPECT_TRUE(r.received.error.error_passive);
  EXPECT_FALSE(r.received.error.restarted);
}

TEST_F(CanSocketOnVcan, InterfaceDownIsReportedAndRecoversWhenItComesBack) {
  CanSocket socket(bus(1), {});
  Frame frame;
  frame.id = 0x301;
  frame.length = 2;
  shell("ip link set " + bus(1) + " down");
  EXPECT_EQ(socket.send(frame), SendStatus::kInterfaceDown);
  shell("ip link set " + bus(1) + " up");
  EXPECT_EQ(socket.send(frame), SendStatus::kSent);
}

TEST_F(CanSocketOnVcan, DeletedAndRecreatedInterfaceIsReboundByName) {
  CanSocket socket(bus(1), {});
  shell("ip link delete dev " + bus(1));
  EXPECT_EQ(receive_within(socket, 1s).status, ReceiveStatus::kInterfaceDown);
  EXPECT_FALSE(socket.reopen());  // gone: an ordinary answer, not an exception
  shell("ip link add dev " + bus(1) + " type vcan && ip link set " + bus(1) + " up");
  ASSERT_TRUE(socket.reopen());
  shell("cansend " + bus(1) + " 181#01");
  const auto r = receive_within(socket, 2s);
  ASSERT_EQ(r.status, ReceiveStatus::kReceived);
  EXPECT_EQ(r.received.frame.id, 0x181U);
}

TEST_F(CanSocketOnVcan, MissingInterfaceIsAClearError) {
  try {
    CanSocket socket("abcdnone0", {});
    FAIL() << "opened a missing interface";
  } catch (const CanError& e) {
    EXPECT_EQ(std::string(e.what()), "CAN interface abcdnone0: No such device");
  }
}

TEST_F(CanSocketOnVcan, InterfaceControlDegradesOnVcanAndSaysSoOnce) {
  InterfaceControl control(bus());
  EXPECT_FALSE(control.state().has_value());
  EXPECT_FALSE(control.error_counters().has_value());
  const auto notice = control.notice();
  ASSERT_TRUE(notice.has_value());
  EXPECT_NE(notice->find(bus()), std::string::npos);
  EXPECT_FALSE(control.notice().has_value());
  EXPECT_FALSE(control.state().has_value());
  EXPECT_FALSE(control.notice().has_value());
}

}  // namespace
}  // namespace abcd::can
