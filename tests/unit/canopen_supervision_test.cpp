// CiA 301's supervision of a node by its master and of the master by the node: abcd's
// heartbeat producer, the consumer entry the boot writes for it, node guarding with its
// toggle bit and life guarding, on both sides, in simulated time.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cstdint>
#include <vector>

#include "abcd/canopen/cia401_device.hpp"
#include "abcd/canopen/configuration.hpp"
#include "abcd/canopen/heartbeat_producer.hpp"
#include "abcd/canopen/node_manager.hpp"
#include "canopen_frames.hpp"

namespace abcd::canopen {
namespace {

using testing::Bytes;
using testing::frame;

constexpr NodeId kNode = 1;
constexpr NodeId kMaster = 127;

can::Frame remote_request(std::uint32_t id) {
  can::Frame f;
  f.id = id;
  f.remote = true;
  f.length = 1;
  return f;
}

bool is_emcy(const can::Frame& f, std::uint16_t code) {
  return f.id == emcy_id(kNode) && f.length == 8 && (f.data[0] | (f.data[1] << 8U)) == code;
}

// --- abcd's heartbeat producer ---

TEST(HeartbeatProducer, BeatsOperationalOnItsGridFromTheStart) {
  HeartbeatProducer producer(kMaster, 0.1);
  producer.start(2.0);
  EXPECT_DOUBLE_EQ(producer.next_wakeup(), 2.0);
  const auto first = producer.on_tick(2.0);
  ASSERT_TRUE(first.has_value());
  EXPECT_EQ(first->id, 0x77FU);
  EXPECT_FALSE(first->remote);
  EXPECT_EQ(testing::bytes(*first), (Bytes{0x05}));
  EXPECT_FALSE(producer.on_tick(2.05).has_value());
  EXPECT_TRUE(producer.on_tick(2.1001).has_value()) << "late by a wake-up's jitter";
  EXPECT_NEAR(producer.next_wakeup(), 2.2, 1e-9) << "the grid, not the late tick";
  EXPECT_TRUE(producer.on_tick(5.0).has_value()) << "after a stall";
  EXPECT_NEAR(producer.next_wakeup(), 5.1, 1e-9) << "no burst of the beats missed";
}

TEST(HeartbeatProducer, APeriodOfZeroProducesNothingAndABadNodeIdIsRefused) {
  HeartbeatProducer off(kMaster, 0.0);
  off.start(0.0);
  EXPECT_EQ(off.next_wakeup(), kNever);
  EXPECT_FALSE(off.on_tick(100.0).has_value());
  EXPECT_THROW(HeartbeatProducer(0, 0.1), std::invalid_argument);
  EXPECT_THROW(HeartbeatProducer(128, 0.1), std::invalid_argument);
}

TEST(HeartbeatProducer, AReloadContinuesTheBeat) {
  HeartbeatProducer before(kMaster, 0.1);
  before.start(0.0);
  (void)before.on_tick(0.0);
  HeartbeatProducer after(kMaster, 0.1);
  after.start(0.03);
  after.continue_from(before);
  EXPECT_NEAR(after.next_wakeup(), 0.1, 1e-9) << "not a second beat at the reload";
}

// --- the consumer entry and guarding in the boot plan ---

const ObjectWrite* find(const std::vector<ObjectWrite>& list, std::uint16_t index,
                        std::uint8_t sub) {
  const auto it = std::find_if(list.begin(), list.end(), [&](const ObjectWrite& w) {
    return w.index == index && w.subindex == sub;
  });
  return it == list.end() ? nullptr : &*it;
}

Cia401Setup setup_with_master() {
  Cia401Setup setup;
  setup.analog_faults = {{1, 0}};
  setup.heartbeat = 0.1;
  setup.master_heartbeat = MasterHeartbeat{kMaster, 0.5};
  setup.guarding = NodeGuarding{0.1, 3};
  return setup;
}

TEST(SupervisionPlan, TheConsumerEntryNamesAbcdAndItsTimeAfterTheErrorValues) {
  const std::vector<ObjectWrite> list = cia401_configuration(setup_with_master());
  const ObjectWrite* entry = find(list, 0x1016, 1);
  ASSERT_NE(entry, nullptr);
  EXPECT_EQ(entry->type, ObjectType::kUnsigned32);
  EXPECT_EQ(entry->value, (Bytes{0xF4, 0x01, 0x7F, 0x00})) << "127 << 16 | 500";
  const auto position = [&](std::uint16_t index) {
    return std::find_if(list.begin(), list.end(),
                        [&](const ObjectWrite& w) { return w.index == index; }) -
           list.begin();
  };
  EXPECT_LT(position(0x6444), position(0x1016)) << "the error value before the watch";
  EXPECT_EQ(find(list, 0x100C, 0), nullptr) << "its heartbeat is in use: no guarding";
}

TEST(SupervisionPlan, WithoutAHeartbeatOfItsOwnTheNodeIsGuardedInTheEdsTypes) {
  Cia401Setup setup = setup_with_master();
  setup.objects.heartbeat_producer = false;
  setup.objects.heartbeat_consumer_entries = 0;
  setup.objects.guard_time_type = ObjectType::kUnsigned32;
  const std::vector<ObjectWrite> list = cia401_configuration(setup);
  EXPECT_EQ(find(list, 0x1017, 0), nullptr);
  EXPECT_EQ(find(list, 0x1016, 1), nullptr) << "no 0x1016 in its EDS";
  const ObjectWrite* guard = find(list, 0x100C, 0);
  const ObjectWrite* factor = find(list, 0x100D, 0);
  ASSERT_NE(guard, nullptr);
  ASSERT_NE(factor, nullptr);
  EXPECT_EQ(guard->type, ObjectType::kUnsigned32);
  EXPECT_EQ(guard->value, (Bytes{100, 0, 0, 0}));
  EXPECT_EQ(factor->value, (Bytes{3}));
  setup.heartbeat = 0.0;  // the module's heartbeat turned off: guarded too
  setup.objects.heartbeat_producer = true;
  EXPECT_NE(find(cia401_configuration(setup), 0x100C, 0), nullptr);
}

TEST(SupervisionPlan, ATypeThatCannotHoldTheValueIsRefused) {
  EXPECT_THROW((void)ObjectWrite::of_unsigned(ObjectType::kUnsigned8, 0x100C, 0, 300, ""),
               std::invalid_argument);
  EXPECT_THROW((void)ObjectWrite::of_unsigned(ObjectType::kInteger16, 0x100C, 0, 1, ""),
               std::invalid_argument);
  EXPECT_EQ(ObjectWrite::of_unsigned(ObjectType::kUnsigned16, 0x100C, 0, 300, "").value,
            (Bytes{0x2C, 0x01}));
}

// --- the module's side: heartbeat consumer, node guarding, life guarding ---

class ModuleSupervisionTest : public ::testing::Test {
 protected:
  ModuleSupervisionTest() : device_(Cia401Options{}) {}

  void SetUp() override {
    device_.power_on(0.0);
    (void)device_.take_outgoing();
  }

  std::vector<can::Frame> send(Seconds t, const can::Frame& f) {
    device_.on_frame(t, f);
    return device_.take_outgoing();
  }

  Bytes sdo(Seconds t, const Bytes& request) {
    const auto answers = send(t, frame(0x601, {request[0], request[1], request[2], request[3],
                                               request[4], request[5], request[6], request[7]}));
    return answers.empty() ? Bytes{} : testing::bytes(answers.front());
  }

  void write_ok(Seconds t, const Bytes& request) {
    EXPECT_EQ(sdo(t, request)[0], 0x60) << "download of " << int{request[2]} << int{request[1]};
  }

  // The error value 1234 on output 1, then NMT start and a pump value of 5000.
  void start_with_error_value(Seconds t) {
    write_ok(t, {0x23, 0x44, 0x64, 0x01, 0xD2, 0x04, 0, 0});
    (void)send(t, frame(0x000, {0x01, kNode}));
    (void)send(t, frame(0x301, {0x88, 0x13, 0, 0, 0, 0, 0, 0}));
    ASSERT_EQ(device_.analog_output(0), 5000);
  }

  // The device's own wake-ups until `until`, with what each sent and when.
  std::vector<std::pair<Seconds, can::Frame>> run_until(Seconds until) {
    std::vector<std::pair<Seconds, can::Frame>> sent;
    while (device_.next_wakeup() <= until) {
      const Seconds t = device_.next_wakeup();
      device_.on_timer(t);
      for (const auto& f : device_.take_outgoing()) sent.emplace_back(t, f);
    }
    return sent;
  }

  Cia401Device device_;
};

TEST_F(ModuleSupervisionTest, ALostConsumedHeartbeatRaises8130AndAppliesTheErrorValue) {
  write_ok(0.0, {0x23, 0x16, 0x10, 0x01, 0xF4, 0x01, 0x7F, 0x00});  // node 127, 500 ms
  start_with_error_value(0.0);
  EXPECT_TRUE(run_until(5.0).empty()) << "the watch starts with the first heartbeat";
  const can::Frame beat = frame(0x77F, {0x05});
  for (const Seconds t : {5.0, 5.1, 5.2}) EXPECT_TRUE(send(t, beat).empty());
  const auto sent = run_until(10.0);
  ASSERT_EQ(sent.size(), 1U);
  EXPECT_DOUBLE_EQ(sent[0].first, 5.7) << "the last heartbeat + 500 ms";
  EXPECT_TRUE(is_emcy(sent[0].second, 0x8130));
  EXPECT_EQ(testing::bytes(sent[0].second), (Bytes{0x30, 0x81, 0x11, 0x01, 0x01, 0, 0, 0}));
  EXPECT_EQ(device_.analog_output(0), 1234);
  EXPECT_EQ(device_.state(), NmtState::kPreOperational) << "0x1029's default";
  const auto back = send(11.0, beat);
  ASSERT_EQ(back.size(), 1U);
  EXPECT_TRUE(is_emcy(back[0], 0x0000)) << "the error reset";
}

TEST_F(ModuleSupervisionTest, HeartbeatsOfAnotherNodeDoNotFeedTheConsumer) {
  write_ok(0.0, {0x23, 0x16, 0x10, 0x01, 0xF4, 0x01, 0x7F, 0x00});
  start_with_error_value(0.0);
  (void)send(1.0, frame(0x77F, {0x05}));
  (void)send(1.4, frame(0x77E, {0x05}));
  const auto sent = run_until(2.0);
  ASSERT_EQ(sent.size(), 1U);
  EXPECT_DOUBLE_EQ(sent[0].first, 1.5);
}

TEST_F(ModuleSupervisionTest, GuardingAnswersTheStateWithAnAlternatingToggle) {
  const can::Frame request = remote_request(0x701);
  std::vector<std::uint8_t> answers;
  for (const Seconds t : {1.0, 1.1}) {
    const auto out = send(t, request);
    ASSERT_EQ(out.size(), 1U);
    EXPECT_EQ(out[0].id, 0x701U);
    answers.push_back(out[0].data[0]);
  }
  (void)send(1.2, frame(0x000, {0x01, kNode}));
  for (const Seconds t : {1.3, 1.4}) answers.push_back(send(t, request).back().data[0]);
  EXPECT_EQ(answers, (std::vector<std::uint8_t>{0x7F, 0xFF, 0x05, 0x85}));
  EXPECT_TRUE(send(1.5, remote_request(0x702)).empty()) << "another node's";
  EXPECT_TRUE(run_until(10.0).empty()) << "no guard time: no life guarding";
}

TEST_F(ModuleSupervisionTest, LifeGuardingLostAfterGuardTimeTimesFactorAppliesTheErrorValue) {
  write_ok(0.0, {0x2B, 0x0C, 0x10, 0x00, 0x64, 0x00, 0, 0});  // guard time 100 ms
  write_ok(0.0, {0x2F, 0x0D, 0x10, 0x00, 0x03, 0, 0, 0});     // life time factor 3
  start_with_error_value(0.0);
  EXPECT_TRUE(run_until(3.0).empty()) << "life guarding starts with the first request";
  (void)send(3.0, remote_request(0x701));
  (void)send(3.1, remote_request(0x701));
  const auto sent = run_until(4.0);
  ASSERT_EQ(sent.size(), 1U);
  EXPECT_DOUBLE_EQ(sent[0].first, 3.4);
  EXPECT_EQ(testing::bytes(sent[0].second), (Bytes{0x30, 0x81, 0x11, 0x02, 0, 0, 0, 0}));
  EXPECT_EQ(device_.analog_output(0), 1234);
  EXPECT_EQ(device_.state(), NmtState::kPreOperational);
}

TEST(ModuleSupervision, TwoConsumerEntriesForOneProducerAreRefused) {
  Cia401Options options;
  options.heartbeat_consumers = 2;
  Cia401Device device(options);
  device.power_on(0.0);
  (void)device.take_outgoing();
  device.on_frame(0.0, frame(0x601, {0x23, 0x16, 0x10, 0x01, 0xF4, 0x01, 0x7F, 0x00}));
  device.on_frame(0.0, frame(0x601, {0x23, 0x16, 0x10, 0x02, 0xE8, 0x03, 0x7F, 0x00}));
  const auto answers = device.take_outgoing();
  ASSERT_EQ(answers.size(), 2U);
  EXPECT_EQ(answers[0].data[0], 0x60);
  EXPECT_EQ(testing::bytes(answers[1]), (Bytes{0x80, 0x16, 0x10, 0x02, 0x43, 0x00, 0x04, 0x06}));
}

TEST(Cia401Profiles, EachHasTheObjectsItsNameSays) {
  const auto has = [](Cia401Profile profile, std::uint16_t index, std::uint8_t sub) {
    Cia401Device device(with_profile(Cia401Options{}, profile));
    device.power_on(0.0);
    return device.dictionary().find(index, sub) != nullptr;
  };
  EXPECT_TRUE(has(Cia401Profile::kFull, 0x1401, 5));
  EXPECT_TRUE(has(Cia401Profile::kFull, 0x1016, 1));
  EXPECT_TRUE(has(Cia401Profile::kFull, 0x100C, 0));
  EXPECT_FALSE(has(Cia401Profile::kNoDeadline, 0x1401, 5));
  EXPECT_TRUE(has(Cia401Profile::kNoDeadline, 0x1016, 1));
  EXPECT_TRUE(has(Cia401Profile::kNoDeadline, 0x1017, 0));
  EXPECT_FALSE(has(Cia401Profile::kNoDeadline, 0x100C, 0));
  EXPECT_FALSE(has(Cia401Profile::kGuardingOnly, 0x1017, 0));
  EXPECT_FALSE(has(Cia401Profile::kGuardingOnly, 0x1016, 0));
  EXPECT_FALSE(has(Cia401Profile::kGuardingOnly, 0x1401, 5));
  EXPECT_TRUE(has(Cia401Profile::kGuardingOnly, 0x100D, 0));
}

// --- both sides: abcd's node manager guarding a module that has no heartbeat ---

class GuardingTest : public ::testing::Test {
 protected:
  GuardingTest()
      : device_(with_profile(Cia401Options{}, Cia401Profile::kGuardingOnly)), master_(config()) {}

  static NodeManagerConfig config() {
    Cia401Setup setup;
    setup.objects.rpdo_deadline = false;
    setup.objects.heartbeat_producer = false;
    setup.objects.heartbeat_consumer_entries = 0;
    setup.analog_faults = {{1, 1234}};
    setup.guarding = NodeGuarding{0.1, 3};
    NodeManagerConfig m;
    m.node = kNode;
    m.configuration = cia401_configuration(setup);
    return m;
  }

  // Both in simulated time until `until`; the master's frames reach the module only while
  // `master_alive`, and the module's answers are dropped while `module_mute`.
  void run(Seconds until) {
    for (int guard = 0; guard < 100000; ++guard) {
      move(now_);
      const Seconds next =
          std::min(master_alive ? master_.next_wakeup() : kNever, device_.next_wakeup());
      if (next > until) break;
      now_ = std::max(now_, next);
      if (master_alive) master_.on_tick(now_);
      device_.on_timer(now_);
    }
    now_ = until;
    move(now_);
  }

  void move(Seconds t) {
    for (int i = 0; i < 100; ++i) {
      const std::vector<can::Frame> out =
          master_alive ? master_.take_outgoing() : std::vector<can::Frame>{};
      for (const can::Frame& f : out) {
        requests += f.remote ? 1 : 0;
        device_.on_frame(t, f);
      }
      const std::vector<can::Frame> answers = device_.take_outgoing();
      for (const can::Frame& f : answers) {
        module_frames.emplace_back(t, f);
        if (!module_mute && master_alive) (void)master_.on_frame(t, f);
      }
      if (out.empty() && answers.empty()) return;
    }
  }

  std::vector<NodeEvent> events() { return master_.take_events(); }

  Cia401Device device_;
  NodeManager master_;
  Seconds now_ = 0.0;
  bool master_alive = true;
  bool module_mute = false;
  int requests = 0;
  std::vector<std::pair<Seconds, can::Frame>> module_frames;
};

TEST_F(GuardingTest, TheMasterGuardsEveryGuardTimeAndTheModuleAnswersWithTheToggle) {
  device_.power_on(0.0);
  master_.start(0.0);
  run(0.05);
  EXPECT_EQ(master_.state(), NodeState::kOperational);
  EXPECT_DOUBLE_EQ(master_.guard_time(), 0.1);
  EXPECT_DOUBLE_EQ(master_.heartbeat_timeout(), 0.3) << "guard time times life time factor";
  requests = 0;
  (void)events();
  run(10.0);
  EXPECT_NEAR(requests, 100, 1);
  EXPECT_EQ(master_.state(), NodeState::kOperational);
  for (const NodeEvent& e : events()) ADD_FAILURE() << e.message;
}

TEST_F(GuardingTest, AnUnansweredMasterFindsTheNodeLostAfterItsLifeTime) {
  device_.power_on(0.0);
  master_.start(0.0);
  run(1.0);
  (void)events();
  module_mute = true;
  run(2.0);
  const std::vector<NodeEvent> lost = events();
  const auto it = std::find_if(lost.begin(), lost.end(), [](const NodeEvent& e) {
    return e.kind == NodeEvent::Kind::kHeartbeatLost;
  });
  ASSERT_NE(it, lost.end());
  EXPECT_GT(it->t, 1.25);
  EXPECT_LE(it->t, 1.35);
  EXPECT_NE(it->message.find("node guarding"), std::string::npos) << it->message;
  module_mute = false;
  run(3.0);
  const std::vector<NodeEvent> back = events();
  EXPECT_TRUE(std::any_of(back.begin(), back.end(), [](const NodeEvent& e) {
    return e.kind == NodeEvent::Kind::kHeartbeatBack;
  }));
  EXPECT_EQ(master_.state(), NodeState::kOperational) << "booted again";
}

TEST_F(GuardingTest, AnAnswerRepeatingTheToggleIsNotTakenForOne) {
  device_.power_on(0.0);
  master_.start(0.0);
  run(1.0);
  (void)events();
  // The module's last answer, heard twice: the second has the toggle the master no longer
  // expects.
  const auto last = std::find_if(module_frames.rbegin(), module_frames.rend(),
                                 [](const auto& sent) { return sent.second.id == 0x701U; });
  ASSERT_NE(last, module_frames.rend());
  EXPECT_TRUE(master_.on_frame(1.0, last->second));
  const std::vector<NodeEvent> seen = events();
  ASSERT_EQ(seen.size(), 1U);
  EXPECT_EQ(seen[0].kind, NodeEvent::Kind::kMalformed);
  EXPECT_NE(seen[0].message.find("toggle"), std::string::npos) << seen[0].message;
}

TEST_F(GuardingTest, WhenTheMasterStopsTheModuleAppliesItsErrorValueWithinItsLifeTime) {
  device_.power_on(0.0);
  master_.start(0.0);
  run(1.0);
  (void)device_.take_outgoing();
  device_.on_frame(1.0, frame(0x301, {0x88, 0x13, 0, 0, 0, 0, 0, 0}));
  ASSERT_EQ(device_.analog_output(0), 5000);
  module_frames.clear();
  master_alive = false;  // abcd killed
  run(3.0);
  const auto emcy = std::find_if(module_frames.begin(), module_frames.end(),
                                 [](const auto& sent) { return is_emcy(sent.second, 0x8130); });
  ASSERT_NE(emcy, module_frames.end());
  EXPECT_LE(emcy->first, 1.0 + 0.3 + 1e-9) << "within the life time of the last request";
  EXPECT_EQ(device_.analog_output(0), 1234);
}

}  // namespace
}  // namespace abcd::canopen
