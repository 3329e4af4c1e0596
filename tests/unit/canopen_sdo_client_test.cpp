#include "abcd/canopen/sdo_client.hpp"

#include <gtest/gtest.h>

#include <string>

#include "canopen_frames.hpp"

namespace abcd::canopen {
namespace {

using testing::Bytes;
using testing::frame;
using testing::Wire;
using testing::wire;

constexpr NodeId kNode = 5;
constexpr std::uint32_t kRequest = 0x605;
constexpr std::uint32_t kAnswer = 0x585;

// Sends the node's answer and returns the client's next frames.
std::vector<Wire> answer(SdoClient& client, Seconds t, std::initializer_list<std::uint8_t> data) {
  EXPECT_TRUE(client.on_frame(t, frame(kAnswer, data)));
  return wire(client.take_outgoing());
}

SdoResult only_result(SdoClient& client) {
  std::vector<SdoResult> results = client.take_results();
  EXPECT_EQ(results.size(), 1U);
  return results.empty() ? SdoResult{} : results.front();
}

TEST(SdoClient, ExpeditedDownloadsSayHowManyOfTheFourBytesCarryData) {
  SdoClient client(kNode);
  client.download(0.0, 0x1017, 0, {0xF4, 0x01});
  client.download(0.0, 0x1029, 1, {0x00});
  client.download(0.0, 0x6444, 1, {0x01, 0x02, 0x03, 0x04});
  client.download(0.0, 0x2000, 3, {0xAA, 0xBB, 0xCC});
  EXPECT_EQ(wire(client.take_outgoing()),
            (std::vector<Wire>{{kRequest, {0x2B, 0x17, 0x10, 0x00, 0xF4, 0x01, 0x00, 0x00}}}));
  EXPECT_EQ(answer(client, 0.01, {0x60, 0x17, 0x10, 0x00, 0, 0, 0, 0}),
            (std::vector<Wire>{{kRequest, {0x2F, 0x29, 0x10, 0x01, 0x00, 0x00, 0x00, 0x00}}}));
  EXPECT_EQ(answer(client, 0.02, {0x60, 0x29, 0x10, 0x01, 0, 0, 0, 0}),
            (std::vector<Wire>{{kRequest, {0x23, 0x44, 0x64, 0x01, 0x01, 0x02, 0x03, 0x04}}}));
  EXPECT_EQ(answer(client, 0.03, {0x60, 0x44, 0x64, 0x01, 0, 0, 0, 0}),
            (std::vector<Wire>{{kRequest, {0x27, 0x00, 0x20, 0x03, 0xAA, 0xBB, 0xCC, 0x00}}}));
  EXPECT_TRUE(answer(client, 0.04, {0x60, 0x00, 0x20, 0x03, 0, 0, 0, 0}).empty());
  const std::vector<SdoResult> results = client.take_results();
  ASSERT_EQ(results.size(), 4U);
  for (const SdoResult& result : results) {
    EXPECT_TRUE(result.ok());
    EXPECT_EQ(result.direction, SdoDirection::kDownload);
  }
  EXPECT_EQ(results[0].index, 0x1017);
  EXPECT_EQ(results[3].subindex, 3);
  EXPECT_EQ(results[0].describe(kNode), "download 0x1017 sub 0 to node 5: done");
  EXPECT_TRUE(client.idle());
  EXPECT_EQ(client.next_wakeup(), kNever);
}

TEST(SdoClient, ExpeditedUploadTakesTheIndicatedSizeOrAllFourBytes) {
  SdoClient client(kNode);
  client.upload(0.0, 0x1000, 0);
  client.upload(0.0, 0x6000, 1);
  client.upload(0.0, 0x1018, 1);
  EXPECT_EQ(wire(client.take_outgoing()),
            (std::vector<Wire>{{kRequest, {0x40, 0x00, 0x10, 0x00, 0, 0, 0, 0}}}));
  EXPECT_EQ(answer(client, 0.01, {0x43, 0x00, 0x10, 0x00, 0x91, 0x01, 0x0F, 0x00}),
            (std::vector<Wire>{{kRequest, {0x40, 0x00, 0x60, 0x01, 0, 0, 0, 0}}}));
  EXPECT_EQ(answer(client, 0.02, {0x4F, 0x00, 0x60, 0x01, 0x03, 0xEE, 0xEE, 0xEE}),
            (std::vector<Wire>{{kRequest, {0x40, 0x18, 0x10, 0x01, 0, 0, 0, 0}}}));
  (void)answer(client, 0.03, {0x42, 0x18, 0x10, 0x01, 0x78, 0x56, 0x34, 0x12});
  const std::vector<SdoResult> results = client.take_results();
  ASSERT_EQ(results.size(), 3U);
  EXPECT_EQ(results[0].data, (Bytes{0x91, 0x01, 0x0F, 0x00}));
  EXPECT_EQ(results[1].data, (Bytes{0x03}));
  EXPECT_EQ(results[2].data, (Bytes{0x78, 0x56, 0x34, 0x12}));
  EXPECT_EQ(results[1].describe(kNode), "upload 0x6000 sub 1 from node 5: 1 bytes (03)");
}

TEST(SdoClient, SegmentedUploadOfTheDeviceNameAlternatesTheToggle) {
  SdoClient client(kNode);
  client.upload(0.0, 0x1008, 0);
  EXPECT_EQ(wire(client.take_outgoing()),
            (std::vector<Wire>{{kRequest, {0x40, 0x08, 0x10, 0x00, 0, 0, 0, 0}}}));
  // "abcd-plant CiA 401 !" is 20 bytes: 7 + 7 + 6.
  EXPECT_EQ(answer(client, 0.1, {0x41, 0x08, 0x10, 0x00, 20, 0, 0, 0}),
            (std::vector<Wire>{{kRequest, {0x60, 0, 0, 0, 0, 0, 0, 0}}}));
  EXPECT_EQ(client.next_wakeup(), 0.1 + 0.5);
  EXPECT_EQ(answer(client, 0.4, {0x00, 'a', 'b', 'c', 'd', '-', 'p', 'l'}),
            (std::vector<Wire>{{kRequest, {0x70, 0, 0, 0, 0, 0, 0, 0}}}));
  // Each answer starts the wait again: 0.9 s since the initiate is not a timeout.
  client.on_tick(0.8);
  EXPECT_EQ(answer(client, 0.8, {0x10, 'a', 'n', 't', ' ', 'C', 'i', 'A'}),
            (std::vector<Wire>{{kRequest, {0x60, 0, 0, 0, 0, 0, 0, 0}}}));
  EXPECT_TRUE(answer(client, 1.2, {0x03, ' ', '4', '0', '1', ' ', '!', 0x00}).empty());
  const SdoResult result = only_result(client);
  ASSERT_TRUE(result.ok());
  EXPECT_EQ(std::string(result.data.begin(), result.data.end()), "abcd-plant CiA 401 !");
  EXPECT_TRUE(client.idle());
}

TEST(SdoClient, SegmentedUploadWithoutSizeEndsAtTheLastSegment) {
  SdoClient client(kNode);
  client.upload(0.0, 0x1008, 0);
  (void)client.take_outgoing();
  (void)answer(client, 0.0, {0x40, 0x08, 0x10, 0x00, 0, 0, 0, 0});
  EXPECT_TRUE(answer(client, 0.0, {0x07, 'a', 'b', 'c', 'd', 0, 0, 0}).empty());
  EXPECT_EQ(only_result(client).data, (Bytes{'a', 'b', 'c', 'd'}));
}

TEST(SdoClient, SegmentedDownloadIndicatesTheSizeAndMarksTheLastSegment) {
  SdoClient client(kNode);
  client.download(0.0, 0x2000, 1, {0, 1, 2, 3, 4, 5, 6, 7, 8, 9});
  EXPECT_EQ(wire(client.take_outgoing()),
            (std::vector<Wire>{{kRequest, {0x21, 0x00, 0x20, 0x01, 10, 0, 0, 0}}}));
  EXPECT_EQ(answer(client, 0.01, {0x60, 0x00, 0x20, 0x01, 0, 0, 0, 0}),
            (std::vector<Wire>{{kRequest, {0x00, 0, 1, 2, 3, 4, 5, 6}}}));
  // toggle 1, n = 4 bytes without data, c = 1
  EXPECT_EQ(answer(client, 0.02, {0x20, 0, 0, 0, 0, 0, 0, 0}),
            (std::vector<Wire>{{kRequest, {0x19, 7, 8, 9, 0, 0, 0, 0}}}));
  EXPECT_TRUE(client.take_results().empty());
  EXPECT_TRUE(answer(client, 0.03, {0x30, 0, 0, 0, 0, 0, 0, 0}).empty());
  EXPECT_TRUE(only_result(client).ok());
}

TEST(SdoClient, DownloadOfFourteenBytesEndsWithAFullSegment) {
  SdoClient client(kNode);
  client.download(0.0, 0x2000, 1, Bytes(14, 0x55));
  (void)client.take_outgoing();
  (void)answer(client, 0.0, {0x60, 0x00, 0x20, 0x01, 0, 0, 0, 0});
  EXPECT_EQ(answer(client, 0.0, {0x20, 0, 0, 0, 0, 0, 0, 0}),
            (std::vector<Wire>{{kRequest, {0x11, 0x55, 0x55, 0x55, 0x55, 0x55, 0x55, 0x55}}}));
}

TEST(SdoClient, TheServersAbortEndsTheTransferWithItsCode) {
  SdoClient client(kNode);
  client.download(0.0, 0x1017, 0, {0x64, 0x00});
  (void)client.take_outgoing();
  EXPECT_TRUE(answer(client, 0.01, {0x80, 0x17, 0x10, 0x00, 0x02, 0x00, 0x01, 0x06}).empty());
  const SdoResult result = only_result(client);
  EXPECT_EQ(result.status, SdoStatus::kAbortedByServer);
  EXPECT_EQ(result.abort_code, 0x06010002U);
  EXPECT_FALSE(result.timed_out());
  EXPECT_EQ(result.describe(kNode),
            "download 0x1017 sub 0 to node 5: refused by the node: 0x06010002 attempt to write "
            "a read only object");
}

TEST(SdoClient, NoAnswerWithinTheTimeoutSendsAbort05040000) {
  SdoClient client(kNode, SdoClient::Options{0.5, 4096});
  client.upload(1.0, 0x1000, 0);
  (void)client.take_outgoing();
  EXPECT_DOUBLE_EQ(client.next_wakeup(), 1.5);
  client.on_tick(1.49);
  EXPECT_TRUE(client.take_outgoing().empty());
  EXPECT_TRUE(client.take_results().empty());
  client.on_tick(1.5);
  EXPECT_EQ(wire(client.take_outgoing()),
            (std::vector<Wire>{{kRequest, {0x80, 0x00, 0x10, 0x00, 0x00, 0x00, 0x04, 0x05}}}));
  const SdoResult result = only_result(client);
  EXPECT_TRUE(result.timed_out());
  EXPECT_EQ(result.describe(kNode),
            "upload 0x1000 sub 0 from node 5: aborted by abcd: 0x05040000 SDO protocol timed out");
  EXPECT_EQ(client.next_wakeup(), kNever);
  // The answer that comes too late is nobody's.
  EXPECT_TRUE(answer(client, 1.6, {0x43, 0x00, 0x10, 0x00, 1, 2, 3, 4}).empty());
  EXPECT_TRUE(client.take_results().empty());
}

TEST(SdoClient, AWrongToggleAbortsWith05030000) {
  SdoClient client(kNode);
  client.upload(0.0, 0x1008, 0);
  (void)client.take_outgoing();
  (void)answer(client, 0.0, {0x41, 0x08, 0x10, 0x00, 20, 0, 0, 0});
  EXPECT_EQ(answer(client, 0.0, {0x10, 'a', 'b', 'c', 'd', 'e', 'f', 'g'}),
            (std::vector<Wire>{{kRequest, {0x80, 0x08, 0x10, 0x00, 0x00, 0x00, 0x03, 0x05}}}));
  const SdoResult result = only_result(client);
  EXPECT_EQ(result.status, SdoStatus::kAbortedByClient);
  EXPECT_EQ(result.abort_code, 0x05030000U);
}

TEST(SdoClient, AWrongToggleInADownloadSegmentsAnswerAborts) {
  SdoClient client(kNode);
  client.download(0.0, 0x2000, 1, Bytes(10, 1));
  (void)client.take_outgoing();
  (void)answer(client, 0.0, {0x60, 0x00, 0x20, 0x01, 0, 0, 0, 0});
  EXPECT_EQ(answer(client, 0.0, {0x30, 0, 0, 0, 0, 0, 0, 0}),
            (std::vector<Wire>{{kRequest, {0x80, 0x00, 0x20, 0x01, 0x00, 0x00, 0x03, 0x05}}}));
  EXPECT_EQ(only_result(client).abort_code, 0x05030000U);
}

TEST(SdoClient, AnAnswerWithAnotherSpecifierAbortsWith05040001) {
  SdoClient client(kNode);
  client.download(0.0, 0x1017, 0, {0x64, 0x00});
  (void)client.take_outgoing();
  EXPECT_EQ(answer(client, 0.0, {0x43, 0x17, 0x10, 0x00, 0, 0, 0, 0}),
            (std::vector<Wire>{{kRequest, {0x80, 0x17, 0x10, 0x00, 0x01, 0x00, 0x04, 0x05}}}));
  EXPECT_EQ(only_result(client).abort_code, 0x05040001U);
}

// A node that rebooted while it was being configured answers the request from before its
// boot-up message as well as the one after: the late answer names another object.
TEST(SdoClient, AnAnswerOrAbortForAnotherObjectIsALateOneAndIgnored) {
  SdoClient client(kNode);
  client.upload(0.0, 0x1000, 0);
  (void)client.take_outgoing();
  EXPECT_TRUE(answer(client, 0.0, {0x43, 0x01, 0x10, 0x00, 0, 0, 0, 0}).empty());
  EXPECT_TRUE(answer(client, 0.0, {0x80, 0x17, 0x10, 0x00, 0x00, 0x00, 0x02, 0x06}).empty());
  EXPECT_TRUE(client.take_results().empty());
  (void)answer(client, 0.1, {0x43, 0x00, 0x10, 0x00, 0x91, 0x01, 0x09, 0x00});
  const std::vector<SdoResult> results = client.take_results();
  ASSERT_EQ(results.size(), 1U);
  EXPECT_TRUE(results[0].ok());
  EXPECT_EQ(results[0].data, (std::vector<std::uint8_t>{0x91, 0x01, 0x09, 0x00}));
}

TEST(SdoClient, SegmentsShorterOrLongerThanIndicatedAbort) {
  SdoClient short_client(kNode);
  short_client.upload(0.0, 0x1008, 0);
  (void)short_client.take_outgoing();
  (void)answer(short_client, 0.0, {0x41, 0x08, 0x10, 0x00, 10, 0, 0, 0});
  EXPECT_EQ(answer(short_client, 0.0, {0x01, 1, 2, 3, 4, 5, 6, 7}),
            (std::vector<Wire>{{kRequest, {0x80, 0x08, 0x10, 0x00, 0x13, 0x00, 0x07, 0x06}}}));

  SdoClient long_client(kNode);
  long_client.upload(0.0, 0x1008, 0);
  (void)long_client.take_outgoing();
  (void)answer(long_client, 0.0, {0x41, 0x08, 0x10, 0x00, 5, 0, 0, 0});
  EXPECT_EQ(answer(long_client, 0.0, {0x01, 1, 2, 3, 4, 5, 6, 7}),
            (std::vector<Wire>{{kRequest, {0x80, 0x08, 0x10, 0x00, 0x12, 0x00, 0x07, 0x06}}}));

  SdoClient big_client(kNode, SdoClient::Options{0.5, 64});
  big_client.upload(0.0, 0x1008, 0);
  (void)big_client.take_outgoing();
  EXPECT_EQ(answer(big_client, 0.0, {0x41, 0x08, 0x10, 0x00, 65, 0, 0, 0}),
            (std::vector<Wire>{{kRequest, {0x80, 0x08, 0x10, 0x00, 0x05, 0x00, 0x04, 0x05}}}));
}

TEST(SdoClient, QueuedTransfersRunOneAfterAnotherInOrder) {
  SdoClient client(kNode);
  client.download(0.0, 0x1800, 2, {0xFF});
  client.upload(0.0, 0x6000, 1);
  client.download(0.0, 0x1800, 5, {0x64, 0x00});
  EXPECT_EQ(client.take_outgoing().size(), 1U);
  EXPECT_FALSE(client.idle());
  // The node refuses the first; the second still runs, then the third.
  EXPECT_EQ(answer(client, 0.1, {0x80, 0x00, 0x18, 0x02, 0x30, 0x00, 0x09, 0x06}),
            (std::vector<Wire>{{kRequest, {0x40, 0x00, 0x60, 0x01, 0, 0, 0, 0}}}));
  EXPECT_DOUBLE_EQ(client.next_wakeup(), 0.6);
  EXPECT_EQ(answer(client, 0.2, {0x4F, 0x00, 0x60, 0x01, 0x02, 0, 0, 0}),
            (std::vector<Wire>{{kRequest, {0x2B, 0x00, 0x18, 0x05, 0x64, 0x00, 0, 0}}}));
  (void)answer(client, 0.3, {0x60, 0x00, 0x18, 0x05, 0, 0, 0, 0});
  const std::vector<SdoResult> results = client.take_results();
  ASSERT_EQ(results.size(), 3U);
  EXPECT_EQ(results[0].abort_code, 0x06090030U);
  EXPECT_EQ(results[0].subindex, 2);
  EXPECT_EQ(results[1].data, (Bytes{0x02}));
  EXPECT_EQ(results[2].subindex, 5);
  EXPECT_TRUE(results[2].ok());
  EXPECT_DOUBLE_EQ(results[2].finished_at, 0.3);
  EXPECT_TRUE(client.idle());
}

TEST(SdoClient, IgnoresOtherNodesShortFramesAndAnswersWhenIdle) {
  SdoClient client(kNode);
  EXPECT_FALSE(client.on_frame(0.0, frame(0x586, {0x60, 0, 0, 0, 0, 0, 0, 0})));
  EXPECT_TRUE(client.on_frame(0.0, frame(kAnswer, {0x60, 0, 0, 0, 0, 0, 0, 0})));
  client.download(0.0, 0x1017, 0, {0x64, 0x00});
  (void)client.take_outgoing();
  EXPECT_TRUE(client.on_frame(0.0, frame(kAnswer, {0x60, 0x17, 0x10, 0x00})));
  EXPECT_TRUE(client.take_results().empty());
  EXPECT_THROW(client.download(0.0, 0x1017, 0, {}), std::invalid_argument);
  client.clear();
  EXPECT_TRUE(client.idle());
  EXPECT_EQ(client.next_wakeup(), kNever);
}

}  // namespace
}  // namespace abcd::canopen
