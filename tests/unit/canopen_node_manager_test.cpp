#include "abcd/canopen/node_manager.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <map>
#include <utility>

#include "canopen_frames.hpp"

namespace abcd::canopen {
namespace {

using testing::Bytes;
using testing::frame;
using testing::Wire;
using testing::wire;

constexpr NodeId kNode = 5;
constexpr std::uint32_t kRequest = 0x605;
using Address = std::pair<std::uint16_t, std::uint8_t>;

// A node that answers every SDO request expedited from `objects`, or with the abort in
// `refuse`, and follows NMT commands. It records everything the master sent.
struct ScriptedNode {
  std::map<Address, Bytes> objects;
  std::map<Address, std::uint32_t> refuse;
  bool silent = false;
  NmtState state = NmtState::kPreOperational;
  std::vector<Wire> heard;

  std::vector<can::Frame> on(const can::Frame& f) {
    heard.push_back({f.id, testing::bytes(f)});
    if (silent) return {};
    if (f.id == kNmtId && f.data[1] == kNode) {
      if (f.data[0] == 0x01) state = NmtState::kOperational;
      if (f.data[0] == 0x80) state = NmtState::kPreOperational;
      return {};
    }
    if (f.id != kRequest) return {};
    const std::uint8_t ccs = f.data[0] >> 5U;
    const Address at{static_cast<std::uint16_t>(f.data[1] | (f.data[2] << 8U)), f.data[3]};
    can::Frame answer = frame(0x585, {0, f.data[1], f.data[2], f.data[3], 0, 0, 0, 0});
    std::uint32_t abort = 0;
    if (const auto refused = refuse.find(at); refused != refuse.end()) {
      abort = refused->second;
    } else if (ccs == 1) {
      const std::size_t n = 4 - ((f.data[0] >> 2U) & 3U);
      objects[at] = Bytes(f.data.begin() + 4, f.data.begin() + 4 + static_cast<long>(n));
      answer.data[0] = 0x60;
    } else if (ccs == 2 && objects.contains(at)) {
      const Bytes& value = objects[at];
      answer.data[0] = static_cast<std::uint8_t>(0x43 | ((4 - value.size()) << 2U));
      std::copy(value.begin(), value.end(), answer.data.begin() + 4);
    } else {
      abort = 0x06020000;
    }
    if (abort != 0) {
      answer.data[0] = 0x80;
      for (std::size_t i = 0; i < 4; ++i) {
        answer.data[4 + i] = static_cast<std::uint8_t>(abort >> (8 * i));
      }
    }
    return {answer};
  }
};

can::Frame heartbeat(NmtState state) {
  return frame(0x705, {static_cast<std::uint8_t>(state)});
}

std::vector<NodeEvent::Kind> kinds(const std::vector<NodeEvent>& events) {
  std::vector<NodeEvent::Kind> out;
  out.reserve(events.size());
  for (const NodeEvent& e : events) out.push_back(e.kind);
  return out;
}

bool has(const std::vector<NodeEvent>& events, NodeEvent::Kind kind) {
  return std::ranges::any_of(events, [&](const NodeEvent& e) { return e.kind == kind; });
}

NodeManagerConfig basic_config() {
  NodeManagerConfig config;
  config.node = kNode;
  config.configuration = {ObjectWrite::u8(0x1800, 2, 0xFF, "TPDO1 transmission type"),
                          ObjectWrite::u16(0x1800, 5, 100, "TPDO1 event timer, ms"),
                          ObjectWrite::u16(0x1017, 0, 100, "producer heartbeat time, ms")};
  return config;
}

class NodeManagerTest : public ::testing::Test {
 protected:
  NodeManagerTest() {
    node.objects[{0x1000, 0}] = {0x91, 0x01, 0x0F, 0x00};
    node.objects[{0x1018, 1}] = {0xAB, 0x01, 0x00, 0x00};
    node.objects[{0x1018, 2}] = {0x01, 0x04, 0x00, 0x00};
    node.objects[{0x6000, 1}] = {0x02};
  }

  // Hands the master's frames to the node and its answers back, all at `t`.
  void exchange(NodeManager& master, Seconds t) {
    for (int i = 0; i < 1000; ++i) {
      const std::vector<can::Frame> out = master.take_outgoing();
      if (out.empty()) return;
      for (const can::Frame& f : out) {
        for (const can::Frame& answer : node.on(f)) EXPECT_TRUE(master.on_frame(t, answer));
      }
    }
    ADD_FAILURE() << "the master never stops talking";
  }

  // The master's frames of this one boot: what the node heard since the last call.
  std::vector<Wire> heard() { return std::exchange(node.heard, {}); }

  // A master that has booted the node, its frames and events of the boot taken.
  NodeManager booted(const NodeManagerConfig& config) {
    NodeManager master(config);
    master.start(0.0);
    exchange(master, 0.0);
    (void)heard();
    (void)master.take_events();
    return master;
  }

  ScriptedNode node;
};

const Wire kStart{0x000, {0x01, 0x05}};

TEST_F(NodeManagerTest, BootChecksTheIdentityWritesTheListReadsTheInputsAndStarts) {
  NodeManagerConfig config = basic_config();
  config.device_profile = 401;
  config.vendor_id = 0x1AB;
  config.product_code = 0x401;
  NodeManager master(config);
  EXPECT_EQ(master.state(), NodeState::kUnknown);
  master.start(0.0);
  EXPECT_EQ(master.state(), NodeState::kConfiguring);
  exchange(master, 0.0);
  EXPECT_EQ(heard(), (std::vector<Wire>{
                         {kRequest, {0x40, 0x00, 0x10, 0x00, 0, 0, 0, 0}},
                         {kRequest, {0x40, 0x18, 0x10, 0x01, 0, 0, 0, 0}},
                         {kRequest, {0x40, 0x18, 0x10, 0x02, 0, 0, 0, 0}},
                         {kRequest, {0x2F, 0x00, 0x18, 0x02, 0xFF, 0, 0, 0}},
                         {kRequest, {0x2B, 0x00, 0x18, 0x05, 0x64, 0x00, 0, 0}},
                         {kRequest, {0x2B, 0x17, 0x10, 0x00, 0x64, 0x00, 0, 0}},
                         {kRequest, {0x40, 0x00, 0x60, 0x01, 0, 0, 0, 0}},
                         kStart,
                     }));
  EXPECT_EQ(master.state(), NodeState::kOperational);
  EXPECT_EQ(node.state, NmtState::kOperational);
  EXPECT_TRUE(master.alive());
  EXPECT_EQ(master.inputs(), 0x02);
  EXPECT_DOUBLE_EQ(master.heartbeat_timeout(), 0.3);
  const std::vector<NodeEvent> events = master.take_events();
  EXPECT_EQ(kinds(events), (std::vector<NodeEvent::Kind>{
                               NodeEvent::Kind::kStateChanged, NodeEvent::Kind::kInputsRead,
                               NodeEvent::Kind::kBootDone, NodeEvent::Kind::kStateChanged}));
  EXPECT_EQ(events[0].message, "node 5: configuring (start of the master)");
  EXPECT_EQ(events[1].message, "node 5: inputs 0x6000 sub 1 = 0x02");
  EXPECT_EQ(events[2].message,
            "node 5: configured, started; heartbeat watched, consumer time 0.3 s");
  EXPECT_FALSE(events[2].warning);
  EXPECT_EQ(master.next_wakeup(), 0.3);
}

TEST_F(NodeManagerTest, TheInputsAreReadAgainAtTheNextHeartbeatOfARunningNode) {
  NodeManager master(basic_config());
  EXPECT_FALSE(master.read_inputs_again(0.0));  // not started
  master.start(0.0);
  EXPECT_FALSE(master.read_inputs_again(0.0));  // booting: the boot reads them
  exchange(master, 0.0);
  (void)heard();
  (void)master.take_events();
  node.objects[{0x6000, 1}] = {0x01};
  EXPECT_TRUE(master.read_inputs_again(0.1));
  EXPECT_TRUE(master.take_outgoing().empty());  // not before the node is heard again
  EXPECT_TRUE(master.on_frame(0.15, heartbeat(NmtState::kOperational)));
  exchange(master, 0.15);
  const Wire read{kRequest, {0x40, 0x00, 0x60, 0x01, 0, 0, 0, 0}};
  EXPECT_EQ(heard(), (std::vector<Wire>{read}));
  EXPECT_EQ(master.inputs(), 0x01);
  const std::vector<NodeEvent> events = master.take_events();
  ASSERT_EQ(kinds(events), (std::vector<NodeEvent::Kind>{NodeEvent::Kind::kInputsRead}));
  EXPECT_EQ(events[0].message, "node 5: inputs 0x6000 sub 1 = 0x01");
  EXPECT_EQ(events[0].inputs, 0x01);

  // Asked again while a read is under way: another read follows it.
  EXPECT_TRUE(master.read_inputs_again(0.2));
  EXPECT_TRUE(master.on_frame(0.25, heartbeat(NmtState::kOperational)));
  EXPECT_TRUE(master.read_inputs_again(0.26));
  node.objects[{0x6000, 1}] = {0x00};
  exchange(master, 0.27);
  EXPECT_EQ(heard(), (std::vector<Wire>{read}));
  EXPECT_TRUE(master.on_frame(0.35, heartbeat(NmtState::kOperational)));
  exchange(master, 0.35);
  EXPECT_EQ(heard(), (std::vector<Wire>{read}));
  EXPECT_EQ(master.inputs(), 0x00);
  EXPECT_EQ(
      kinds(master.take_events()),
      (std::vector<NodeEvent::Kind>{NodeEvent::Kind::kInputsRead, NodeEvent::Kind::kInputsRead}));

  node.refuse[{0x6000, 1}] = 0x06040047;
  EXPECT_TRUE(master.read_inputs_again(0.4));
  EXPECT_TRUE(master.on_frame(0.45, heartbeat(NmtState::kOperational)));
  exchange(master, 0.45);
  const std::vector<NodeEvent> refused = master.take_events();
  ASSERT_EQ(kinds(refused), (std::vector<NodeEvent::Kind>{NodeEvent::Kind::kInputsUnread}));
  EXPECT_TRUE(refused[0].warning);
  EXPECT_EQ(refused[0].abort_code, 0x06040047U);
  EXPECT_EQ(master.state(), NodeState::kOperational);
  EXPECT_EQ(master.inputs(), 0x00);

  master.on_tick(1.0);  // no heartbeat for longer than 0.3 s: lost
  ASSERT_TRUE(has(master.take_events(), NodeEvent::Kind::kHeartbeatLost));
  EXPECT_FALSE(master.read_inputs_again(1.0));
}

TEST_F(NodeManagerTest, AnUpdatedObjectIsWrittenToTheRunningNodeAtOnceAndAtEveryBoot) {
  NodeManagerConfig config = basic_config();
  config.configuration.push_back(ObjectWrite::i32(0x6444, 1, 0, "analog output 1 error value"));
  NodeManager master = booted(config);
  const ObjectWrite learned = ObjectWrite::i32(0x6444, 1, 5125, "analog output 1 error value");
  EXPECT_TRUE(master.update_object(1.0, learned));
  exchange(master, 1.0);
  const Wire write{kRequest, {0x23, 0x44, 0x64, 0x01, 0x05, 0x14, 0, 0}};
  EXPECT_EQ(heard(), (std::vector<Wire>{write}));
  EXPECT_EQ((node.objects[{0x6444, 1}]), (Bytes{0x05, 0x14, 0, 0}));
  const std::vector<NodeEvent> events = master.take_events();
  ASSERT_EQ(kinds(events), (std::vector<NodeEvent::Kind>{NodeEvent::Kind::kObjectWritten}));
  EXPECT_EQ(events[0].message,
            "node 5: written: 0x6444 sub 1 = 5125 (i32): analog output 1 error value");
  EXPECT_FALSE(master.update_object(1.1, learned));  // in force already: nothing is sent
  EXPECT_TRUE(master.take_outgoing().empty());
  EXPECT_EQ(master.config(), config);  // a reload still recognises the node's configuration

  // A power cycle: the boot writes the updated value, once, in the configured place.
  node.objects.erase({0x6444, 1});
  EXPECT_TRUE(master.on_frame(2.0, frame(0x705, {0x00})));
  exchange(master, 2.0);
  const std::vector<Wire> boot = heard();
  EXPECT_EQ(std::ranges::count(boot, write), 1);
  EXPECT_EQ(boot.back(), kStart);
  EXPECT_EQ((node.objects[{0x6444, 1}]), (Bytes{0x05, 0x14, 0, 0}));
}

TEST_F(NodeManagerTest, AnObjectUpdatedDuringAReadOrABootIsWrittenAfterIt) {
  NodeManagerConfig config = basic_config();
  NodeManager master = booted(config);
  EXPECT_TRUE(master.read_inputs_again(0.1));
  EXPECT_TRUE(master.on_frame(0.15, heartbeat(NmtState::kOperational)));
  // The read's request is out, unanswered yet, when the update comes.
  const std::vector<can::Frame> read = master.take_outgoing();
  ASSERT_EQ(read.size(), 1U);
  EXPECT_TRUE(master.update_object(0.16, ObjectWrite::u16(0x1800, 5, 250, "event timer")));
  EXPECT_TRUE(master.take_outgoing().empty());  // one transfer at a time
  for (const can::Frame& answer : node.on(read.front())) EXPECT_TRUE(master.on_frame(0.17, answer));
  exchange(master, 0.17);
  EXPECT_EQ(heard(), (std::vector<Wire>{{kRequest, {0x40, 0x00, 0x60, 0x01, 0, 0, 0, 0}},
                                        {kRequest, {0x2B, 0x00, 0x18, 0x05, 0xFA, 0x00, 0, 0}}}));
  EXPECT_EQ(kinds(master.take_events()),
            (std::vector<NodeEvent::Kind>{NodeEvent::Kind::kInputsRead,
                                          NodeEvent::Kind::kObjectWritten}));

  // During a boot, past the object's step: written once the node is started.
  EXPECT_TRUE(master.on_frame(1.0, frame(0x705, {0x00})));
  std::vector<can::Frame> boot = master.take_outgoing();
  for (int step = 0; step < 3; ++step) {  // 0x1800 sub 2, sub 5, 0x1017
    ASSERT_EQ(boot.size(), 1U);
    for (const can::Frame& answer : node.on(boot.front()))
      EXPECT_TRUE(master.on_frame(1.0, answer));
    boot = master.take_outgoing();
  }
  EXPECT_TRUE(master.update_object(1.0, ObjectWrite::u16(0x1800, 5, 500, "event timer")));
  for (const can::Frame& f : boot) {
    for (const can::Frame& answer : node.on(f)) EXPECT_TRUE(master.on_frame(1.0, answer));
  }
  exchange(master, 1.0);
  const std::vector<Wire> rest = heard();
  ASSERT_GE(rest.size(), 2U);
  EXPECT_EQ(rest[rest.size() - 2], kStart);
  EXPECT_EQ(rest.back(), (Wire{kRequest, {0x2B, 0x00, 0x18, 0x05, 0xF4, 0x01, 0, 0}}));
}

TEST_F(NodeManagerTest, AnUpdateForALostNodeWaitsForItsBootAndARefusalIsReported) {
  NodeManager master = booted(basic_config());
  master.on_tick(1.0);  // no heartbeat: lost
  ASSERT_TRUE(has(master.take_events(), NodeEvent::Kind::kHeartbeatLost));
  EXPECT_TRUE(master.update_object(1.1, ObjectWrite::u16(0x1017, 0, 200, "heartbeat")));
  EXPECT_TRUE(master.take_outgoing().empty());
  EXPECT_TRUE(master.on_frame(1.2, heartbeat(NmtState::kOperational)));  // back: a boot
  exchange(master, 1.2);
  const std::vector<Wire> boot = heard();
  EXPECT_EQ(std::ranges::count(boot, Wire{kRequest, {0x2B, 0x17, 0x10, 0x00, 0xC8, 0x00, 0, 0}}),
            1);
  EXPECT_DOUBLE_EQ(master.heartbeat_timeout(), 0.6);  // derived from the updated value
  (void)master.take_events();

  node.refuse[{0x6444, 1}] = 0x06090030;
  EXPECT_TRUE(master.update_object(2.0, ObjectWrite::i32(0x6444, 1, 1, "error value")));
  exchange(master, 2.0);
  const std::vector<NodeEvent> events = master.take_events();
  ASSERT_EQ(kinds(events), (std::vector<NodeEvent::Kind>{NodeEvent::Kind::kObjectRefused}));
  EXPECT_TRUE(events[0].warning);
  EXPECT_EQ(events[0].index, 0x6444);
  EXPECT_EQ(events[0].abort_code, 0x06090030U);
  EXPECT_EQ(master.state(), NodeState::kOperational);
  // Not in force: the same value is sent again when asked, and then it holds.
  node.refuse.clear();
  EXPECT_TRUE(master.update_object(3.0, ObjectWrite::i32(0x6444, 1, 1, "error value")));
  exchange(master, 3.0);
  EXPECT_EQ(kinds(master.take_events()),
            (std::vector<NodeEvent::Kind>{NodeEvent::Kind::kObjectWritten}));
  EXPECT_FALSE(master.update_object(3.1, ObjectWrite::i32(0x6444, 1, 1, "error value")));
}

TEST_F(NodeManagerTest, AReadOfTheInputsIsDroppedWhenTheNodeIsLost) {
  NodeManager master = booted(basic_config());
  node.silent = true;
  EXPECT_TRUE(master.read_inputs_again(0.1));
  EXPECT_TRUE(master.on_frame(0.15, heartbeat(NmtState::kOperational)));
  EXPECT_EQ(master.take_outgoing().size(), 1U);  // the read
  master.on_tick(0.5);                           // 0.3 s after that heartbeat: lost
  master.on_tick(1.0);                           // past the read's SDO timeout
  EXPECT_TRUE(master.take_outgoing().empty());   // not even an abort for the lost node
  EXPECT_FALSE(has(master.take_events(), NodeEvent::Kind::kInputsUnread));
}

TEST_F(NodeManagerTest, ANodeWithoutHeartbeatHasItsInputsReadAtOnce) {
  NodeManagerConfig config = basic_config();
  config.configuration.pop_back();  // no producer heartbeat
  NodeManager master = booted(config);
  EXPECT_TRUE(master.read_inputs_again(0.1));
  exchange(master, 0.1);
  EXPECT_EQ(heard(), (std::vector<Wire>{{kRequest, {0x40, 0x00, 0x60, 0x01, 0, 0, 0, 0}}}));
}

TEST_F(NodeManagerTest, AnUnansweredReadOfTheInputsLeavesTheBeatingNodeRunning) {
  NodeManager master = booted(basic_config());
  node.silent = true;
  EXPECT_TRUE(master.read_inputs_again(0.1));
  std::vector<NodeEvent> events;
  for (Seconds t = 0.15; t < 1.5; t += 0.05) {
    EXPECT_TRUE(master.on_frame(t, heartbeat(NmtState::kOperational)));
    master.on_tick(t);
    for (NodeEvent& e : master.take_events()) events.push_back(std::move(e));
  }
  EXPECT_EQ(kinds(events), (std::vector<NodeEvent::Kind>{NodeEvent::Kind::kInputsUnread}));
  EXPECT_EQ(master.state(), NodeState::kOperational);
  EXPECT_TRUE(master.read_inputs_again(1.5));  // and it can be asked again
}

TEST_F(NodeManagerTest, WatchingOnlyReadsNoInputs) {
  NodeManagerConfig config = basic_config();
  config.nmt_commands = false;
  NodeManager master(config);
  master.start(0.0);
  EXPECT_TRUE(master.on_frame(0.1, heartbeat(NmtState::kOperational)));
  EXPECT_FALSE(master.read_inputs_again(0.2));
  EXPECT_TRUE(master.take_outgoing().empty());
}

TEST_F(NodeManagerTest, ARefusedObjectIsReportedAndTheBootGoesOn) {
  node.refuse[{0x1800, 5}] = 0x06010002;
  NodeManager master(basic_config());
  master.start(0.0);
  exchange(master, 0.0);
  const std::vector<Wire> frames = heard();
  ASSERT_EQ(frames.size(), 5U);
  EXPECT_EQ(frames[2], (Wire{kRequest, {0x2B, 0x17, 0x10, 0x00, 0x64, 0x00, 0, 0}}));
  EXPECT_EQ(frames[4], kStart);
  EXPECT_EQ(master.state(), NodeState::kOperational);
  const std::vector<NodeEvent> events = master.take_events();
  const auto refused = std::ranges::find(events, NodeEvent::Kind::kObjectRefused, &NodeEvent::kind);
  ASSERT_NE(refused, events.end());
  EXPECT_EQ(refused->index, 0x1800);
  EXPECT_EQ(refused->subindex, 5);
  EXPECT_EQ(refused->abort_code, 0x06010002U);
  EXPECT_TRUE(refused->warning);
  EXPECT_EQ(refused->message,
            "node 5: download 0x1800 sub 5 to node 5: refused by the node: 0x06010002 attempt to "
            "write a read only object; left as it is: 0x1800 sub 5 = 100 (u16): TPDO1 event "
            "timer, ms");
  const auto done = std::ranges::find(events, NodeEvent::Kind::kBootDone, &NodeEvent::kind);
  ASSERT_NE(done, events.end());
  EXPECT_EQ(done->message,
            "node 5: configured (1 objects refused), started; heartbeat watched, consumer time "
            "0.3 s");
}

TEST_F(NodeManagerTest, WatchOnlySendsNothingAndTracksTheState) {
  NodeManagerConfig config = basic_config();
  config.nmt_commands = false;
  config.heartbeat_timeout = 0.5;
  NodeManager master(config);
  master.start(0.0);
  EXPECT_EQ(master.next_wakeup(), kNever);  // the consumer waits for a first heartbeat
  EXPECT_TRUE(master.on_frame(0.1, frame(0x705, {0x00})));
  EXPECT_EQ(master.state(), NodeState::kBootUp);
  (void)master.on_frame(0.2, heartbeat(NmtState::kPreOperational));
  EXPECT_EQ(master.state(), NodeState::kPreOperational);
  (void)master.on_frame(0.3, heartbeat(NmtState::kOperational));
  EXPECT_EQ(master.state(), NodeState::kOperational);
  EXPECT_DOUBLE_EQ(master.next_wakeup(), 0.8);
  master.on_tick(0.8);
  EXPECT_EQ(master.state(), NodeState::kUnknown);
  EXPECT_FALSE(master.alive());
  (void)master.on_frame(2.0, heartbeat(NmtState::kStopped));
  EXPECT_EQ(master.state(), NodeState::kStopped);
  EXPECT_TRUE(master.alive());
  EXPECT_DOUBLE_EQ(master.last_sign_of_life(), 2.0);
  master.on_tick(2.1);
  EXPECT_TRUE(master.take_outgoing().empty());
  const std::vector<NodeEvent> events = master.take_events();
  EXPECT_TRUE(has(events, NodeEvent::Kind::kHeartbeatLost));
  EXPECT_TRUE(has(events, NodeEvent::Kind::kHeartbeatBack));
  EXPECT_EQ(events.front().message, "node 5: boot-up");
}

TEST_F(NodeManagerTest, ALostHeartbeatIsReportedAndItsReturnConfiguresAndStartsAgain) {
  NodeManager master(basic_config());
  master.start(0.0);
  exchange(master, 0.0);
  (void)heard();
  for (int i = 1; i <= 10; ++i) {
    (void)master.on_frame(0.1 * i, heartbeat(NmtState::kOperational));
    master.on_tick(0.1 * i);
  }
  EXPECT_DOUBLE_EQ(master.next_wakeup(), 1.3);
  (void)master.take_events();
  master.on_tick(1.29);
  EXPECT_TRUE(master.alive());
  master.on_tick(1.3);
  EXPECT_FALSE(master.alive());
  EXPECT_EQ(master.state(), NodeState::kUnknown);
  const std::vector<NodeEvent> lost = master.take_events();
  ASSERT_FALSE(lost.empty());
  EXPECT_EQ(lost.front().kind, NodeEvent::Kind::kHeartbeatLost);
  EXPECT_EQ(lost.front().message, "node 5: heartbeat lost: silent for 0.3 s (consumer time 0.3 s)");
  EXPECT_EQ(master.next_wakeup(), kNever);  // nothing to do until it speaks again
  master.on_tick(4.0);
  EXPECT_TRUE(master.take_outgoing().empty());

  (void)master.on_frame(5.0, heartbeat(NmtState::kOperational));
  exchange(master, 5.0);
  const std::vector<Wire> again = heard();
  ASSERT_EQ(again.size(), 5U);
  EXPECT_EQ(again[0], (Wire{kRequest, {0x2F, 0x00, 0x18, 0x02, 0xFF, 0, 0, 0}}));
  EXPECT_EQ(again[4], kStart);
  EXPECT_EQ(master.state(), NodeState::kOperational);
  EXPECT_TRUE(has(master.take_events(), NodeEvent::Kind::kHeartbeatBack));
  EXPECT_DOUBLE_EQ(master.next_wakeup(), 5.3);
}

TEST_F(NodeManagerTest, ABootUpWhileConfiguringStartsTheBootAgain) {
  NodeManager master(basic_config());
  master.start(0.0);
  EXPECT_EQ(wire(master.take_outgoing()),
            (std::vector<Wire>{{kRequest, {0x2F, 0x00, 0x18, 0x02, 0xFF, 0, 0, 0}}}));
  (void)master.on_frame(0.01, frame(0x585, {0x60, 0x00, 0x18, 0x02, 0, 0, 0, 0}));
  EXPECT_EQ(wire(master.take_outgoing()),
            (std::vector<Wire>{{kRequest, {0x2B, 0x00, 0x18, 0x05, 0x64, 0x00, 0, 0}}}));
  (void)master.take_events();
  // The node reboots before it answers: its SDO server forgot the transfer.
  EXPECT_TRUE(master.on_frame(0.02, frame(0x705, {0x00})));
  EXPECT_EQ(wire(master.take_outgoing()),
            (std::vector<Wire>{{kRequest, {0x2F, 0x00, 0x18, 0x02, 0xFF, 0, 0, 0}}}));
  const std::vector<NodeEvent> events = master.take_events();
  ASSERT_EQ(events.size(), 1U);
  EXPECT_EQ(events[0].message, "node 5: configuring (boot-up message)");
  EXPECT_EQ(master.reported_state(), NmtState::kBootUp);
  EXPECT_DOUBLE_EQ(master.next_wakeup(), 0.52);
  (void)master.on_frame(0.03, frame(0x585, {0x60, 0x00, 0x18, 0x02, 0, 0, 0, 0}));
  exchange(master, 0.03);
  const std::vector<Wire> rest = heard();
  ASSERT_EQ(rest.size(), 4U);
  EXPECT_EQ(rest[0], (Wire{kRequest, {0x2B, 0x00, 0x18, 0x05, 0x64, 0x00, 0, 0}}));
  EXPECT_EQ(rest[3], kStart);
}

TEST_F(NodeManagerTest, ASilentNodeIsTriedAgainWithABoundedBackOffForEver) {
  node.silent = true;
  NodeManager master(basic_config());
  master.start(0.0);
  exchange(master, 0.0);
  std::vector<Seconds> requests{0.0};
  std::vector<Seconds> aborts;
  Seconds t = 0.0;
  while (requests.size() < 8) {
    t = master.next_wakeup();
    ASSERT_NE(t, kNever);
    master.on_tick(t);
    for (const can::Frame& f : master.take_outgoing()) {
      ASSERT_EQ(f.id, kRequest);
      if (f.data[0] == 0x80) {
        EXPECT_EQ(testing::bytes(f), (Bytes{0x80, 0x00, 0x18, 0x02, 0x00, 0x00, 0x04, 0x05}));
        aborts.push_back(t);
      } else {
        EXPECT_EQ(f.data[0], 0x2F);
        requests.push_back(t);
      }
    }
  }
  // 0.5 s timeout, then 1, 2, 4, 8, 10, 10, 10 s of waiting
  const std::vector<Seconds> expected{0.0, 1.5, 4.0, 8.5, 17.0, 27.5, 38.0, 48.5};
  ASSERT_EQ(requests.size(), expected.size());
  for (std::size_t i = 0; i < expected.size(); ++i) EXPECT_NEAR(requests[i], expected[i], 1e-9);
  EXPECT_NEAR(aborts.at(0), 0.5, 1e-9);
  EXPECT_FALSE(master.alive());
  EXPECT_EQ(master.state(), NodeState::kConfiguring);
  const std::vector<NodeEvent> events = master.take_events();
  const auto first = std::ranges::find(events, NodeEvent::Kind::kNotAnswering, &NodeEvent::kind);
  ASSERT_NE(first, events.end());
  EXPECT_EQ(first->message,
            "node 5: does not answer (download 0x1800 sub 2 to node 5: aborted by abcd: "
            "0x05040000 SDO protocol timed out); trying again in 1 s");

  // A heartbeat does not cut the wait short; a boot-up does, and the node then answers.
  master.on_tick(master.next_wakeup());
  (void)master.take_outgoing();
  const Seconds waiting_until = master.next_wakeup();
  (void)master.on_frame(t + 1.0, heartbeat(NmtState::kPreOperational));
  EXPECT_TRUE(master.take_outgoing().empty());
  EXPECT_EQ(master.next_wakeup(), waiting_until);
  node.silent = false;
  (void)master.on_frame(t + 2.0, frame(0x705, {0x00}));
  exchange(master, t + 2.0);
  EXPECT_EQ(node.heard.back(), kStart);
  EXPECT_EQ(master.state(), NodeState::kOperational);
}

TEST_F(NodeManagerTest, APreOperationalHeartbeatAfterTheStartConfiguresAgain) {
  NodeManager master(basic_config());
  master.start(0.0);
  exchange(master, 0.0);
  (void)heard();
  // Sent before the node took the start: not a fall back.
  (void)master.on_frame(0.05, heartbeat(NmtState::kPreOperational));
  EXPECT_TRUE(master.take_outgoing().empty());
  EXPECT_EQ(master.state(), NodeState::kOperational);
  (void)master.take_events();
  // The node timed out its RPDO and fell back (0x1029).
  (void)master.on_frame(2.0, heartbeat(NmtState::kPreOperational));
  EXPECT_EQ(master.state(), NodeState::kConfiguring);
  const std::vector<NodeEvent> events = master.take_events();
  ASSERT_FALSE(events.empty());
  EXPECT_EQ(events.back().message, "node 5: configuring (heartbeat reports pre-operational)");
  exchange(master, 2.0);
  EXPECT_EQ(heard().back(), kStart);
}

TEST_F(NodeManagerTest, AStoppedNodeIsSentToPreOperationalBeforeItsSdoTransfers) {
  NodeManager master(basic_config());
  master.start(0.0);
  exchange(master, 0.0);
  (void)heard();
  (void)master.on_frame(1.0, heartbeat(NmtState::kStopped));
  exchange(master, 1.0);
  const std::vector<Wire> frames = heard();
  ASSERT_EQ(frames.size(), 6U);
  EXPECT_EQ(frames[0], (Wire{0x000, {0x80, 0x05}}));
  EXPECT_EQ(frames[1].id, kRequest);
  EXPECT_EQ(frames[5], kStart);
}

TEST_F(NodeManagerTest, AWrongIdentityIsNeitherConfiguredNorStartedUntilItsNextBootUp) {
  NodeManagerConfig config = basic_config();
  config.vendor_id = 0x1AC;
  NodeManager master(config);
  master.start(0.0);
  exchange(master, 0.0);
  EXPECT_EQ(heard(), (std::vector<Wire>{{kRequest, {0x40, 0x18, 0x10, 0x01, 0, 0, 0, 0}}}));
  const std::vector<NodeEvent> events = master.take_events();
  const auto mismatch =
      std::ranges::find(events, NodeEvent::Kind::kIdentityMismatch, &NodeEvent::kind);
  ASSERT_NE(mismatch, events.end());
  EXPECT_EQ(mismatch->message,
            "node 5: vendor-ID 0x000001AB, expected 0x000001AC; not configured nor started "
            "until its next boot-up");
  EXPECT_EQ(master.next_wakeup(), kNever);
  (void)master.on_frame(1.0, heartbeat(NmtState::kPreOperational));
  EXPECT_TRUE(master.take_outgoing().empty());
  EXPECT_EQ(master.state(), NodeState::kPreOperational);

  node.objects[{0x1018, 1}] = {0xAC, 0x01, 0x00, 0x00};  // the right module now
  (void)master.on_frame(2.0, frame(0x705, {0x00}));
  exchange(master, 2.0);
  EXPECT_EQ(heard().back(), kStart);
}

TEST_F(NodeManagerTest, ADeviceTypeOfAnotherProfileIsRejected) {
  NodeManagerConfig config = basic_config();
  config.device_profile = 402;
  NodeManager master(config);
  master.start(0.0);
  exchange(master, 0.0);
  EXPECT_EQ(heard().size(), 1U);
  const std::vector<NodeEvent> events = master.take_events();
  ASSERT_TRUE(has(events, NodeEvent::Kind::kIdentityMismatch));
}

TEST_F(NodeManagerTest, ARefusedHeartbeatLeavesTheNodeUnwatched) {
  node.refuse[{0x1017, 0}] = 0x06090030;
  NodeManager master(basic_config());
  master.start(0.0);
  exchange(master, 0.0);
  EXPECT_EQ(master.heartbeat_timeout(), kNever);
  EXPECT_EQ(master.next_wakeup(), kNever);
  master.on_tick(100.0);
  EXPECT_TRUE(master.alive());
  EXPECT_EQ(master.state(), NodeState::kOperational);
  EXPECT_FALSE(has(master.take_events(), NodeEvent::Kind::kHeartbeatLost));
}

TEST_F(NodeManagerTest, EmcysAreDecodedAndShortOnesReported) {
  NodeManager master(basic_config());
  EXPECT_TRUE(master.on_frame(1.0, frame(0x085, {0x50, 0x82, 0x11, 0, 0, 0, 0, 0})));
  EXPECT_TRUE(master.on_frame(1.1, frame(0x085, {0x50, 0x82})));
  EXPECT_TRUE(master.on_frame(1.2, frame(0x085, {0, 0, 0, 0, 0, 0, 0, 0})));
  const std::vector<NodeEvent> events = master.take_events();
  ASSERT_EQ(events.size(), 3U);
  EXPECT_EQ(events[0].kind, NodeEvent::Kind::kEmcy);
  ASSERT_TRUE(events[0].emcy.has_value());
  EXPECT_EQ(events[0].emcy->error_code, 0x8250);
  EXPECT_TRUE(events[0].warning);
  EXPECT_EQ(events[0].message,
            "node 5: EMCY 0x8250 RPDO timeout, error register 0x11, manufacturer 00 00 00 00 00");
  EXPECT_EQ(events[1].kind, NodeEvent::Kind::kMalformed);
  EXPECT_EQ(events[1].message, "node 5: EMCY of node 5 has 2 bytes, not 8");
  EXPECT_EQ(events[2].kind, NodeEvent::Kind::kEmcy);
  EXPECT_FALSE(events[2].warning);
  EXPECT_TRUE(master.alive());
  EXPECT_DOUBLE_EQ(master.last_sign_of_life(), 1.2);
}

TEST_F(NodeManagerTest, FramesOfOtherNodesAndFunctionsAreNotTaken) {
  NodeManager master(basic_config());
  EXPECT_FALSE(master.on_frame(0.0, frame(0x706, {0x05})));
  EXPECT_FALSE(master.on_frame(0.0, frame(0x185, {0x01})));
  EXPECT_FALSE(master.on_frame(0.0, frame(0x586, {0x60, 0, 0, 0, 0, 0, 0, 0})));
  EXPECT_TRUE(master.on_frame(0.0, frame(0x705, {0x42})));  // no NMT state
  EXPECT_EQ(master.take_events().at(0).kind, NodeEvent::Kind::kMalformed);
  EXPECT_FALSE(master.alive());
}

}  // namespace
}  // namespace abcd::canopen
