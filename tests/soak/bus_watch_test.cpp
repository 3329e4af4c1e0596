#include "bus_watch.hpp"

#include <gtest/gtest.h>

#include "../unit/canopen_frames.hpp"
#include "abcd/canopen/cia401_device.hpp"

namespace abcd::soak {
namespace {

using canopen::Cia401Device;
using canopen::testing::frame;
namespace cia401_input = canopen::cia401_input;

// What the emulated module answers to a read of `index` sub `sub`, as abcd asks it whenever
// it configures the node.
can::Frame answer_of(Cia401Device& device, std::uint16_t index, std::uint8_t sub) {
  device.on_frame(1.0, frame(0x602, {0x40, static_cast<std::uint8_t>(index & 0xFFU),
                                     static_cast<std::uint8_t>(index >> 8U), sub, 0, 0, 0, 0}));
  const auto sent = device.take_outgoing();
  EXPECT_EQ(sent.size(), 1U);
  return sent.empty() ? can::Frame{} : sent.front();
}

class SoakSdoInputs : public ::testing::Test {
 protected:
  SoakSdoInputs() : device_(options()) {
    device_.power_on(0.0);
    (void)device_.take_outgoing();
  }
  static canopen::Cia401Options options() {
    canopen::Cia401Options o;
    o.node_id = 2;
    return o;
  }
  Cia401Device device_;
};

TEST_F(SoakSdoInputs, TheModulesAnswerToAReadOfTheInputsGivesTheirByte) {
  device_.set_digital_inputs(0.5, cia401_input::kLowerSwitch | cia401_input::kUpperSwitch);
  const can::Frame answer = answer_of(device_, 0x6000, 1);
  EXPECT_EQ(inputs_in_sdo_answer(2, answer), 0x03);
  EXPECT_EQ(inputs_in_sdo_answer(3, answer), std::nullopt) << "another node's answer";
}

TEST_F(SoakSdoInputs, OtherAnswersAndFramesGiveNothing) {
  EXPECT_EQ(inputs_in_sdo_answer(2, answer_of(device_, 0x1000, 0)), std::nullopt)
      << "another object";
  EXPECT_EQ(inputs_in_sdo_answer(2, answer_of(device_, 0x6000, 0)), std::nullopt)
      << "another sub-index";
  EXPECT_EQ(inputs_in_sdo_answer(2, answer_of(device_, 0x6000, 9)), std::nullopt) << "an abort";
  EXPECT_EQ(inputs_in_sdo_answer(2, frame(0x582, {0x60, 0x00, 0x60, 0x01, 0x03, 0, 0, 0})),
            std::nullopt)
      << "a download's confirmation";
  EXPECT_EQ(inputs_in_sdo_answer(2, frame(0x582, {0x42, 0x00, 0x60, 0x01, 0x03, 0, 0, 0})), 0x03)
      << "expedited without the size, which abcd's client takes too";
  EXPECT_EQ(inputs_in_sdo_answer(2, frame(0x582, {0x41, 0x00, 0x60, 0x01, 0x01, 0, 0, 0})),
            std::nullopt)
      << "segmented: the size, not the data";
  EXPECT_EQ(inputs_in_sdo_answer(2, frame(0x582, {0x4F, 0x00, 0x60, 0x01})), std::nullopt)
      << "short";
}

}  // namespace
}  // namespace abcd::soak
