// The EDS reader and what it derives of a CiA 401 module, against the emulator's own EDS
// (which must be the one abcd-plant --eds writes) and a third-party-shaped coupler's.
#include "abcd/canopen/eds.hpp"

#include <gtest/gtest.h>

#include <algorithm>

#include "../files.hpp"
#include "abcd/canopen/cia401_device.hpp"

namespace abcd::canopen {
namespace {

using testing::slurp;

const std::string kPlantEds = ABCD_SOURCE_DIR "/tests/eds/abcd-plant.eds";
const std::string kCouplerEds = ABCD_SOURCE_DIR "/tests/eds/coupler-2ao.eds";

std::string error_of(const std::string& text) {
  try {
    (void)cia401_module(Eds::parse(text, "m.eds"), 1, 1);
  } catch (const EdsError& e) {
    return e.what();
  }
  return "";
}

TEST(Eds, TheEmulatorsEdsInTestsIsTheOneItWritesFromItsDictionary) {
  Cia401Device device({1});
  device.power_on(0.0);
  EXPECT_EQ(device.eds(), slurp(kPlantEds)) << "run: abcd-plant --eds > tests/eds/abcd-plant.eds";
}

TEST(Eds, TheEmulatorIsTheTextbookModule) {
  const Eds eds = Eds::load(kPlantEds);
  const Cia401Module m = cia401_module(eds, 5, 3);
  EXPECT_EQ(m.device_profile, 401);
  EXPECT_EQ(m.vendor_id, 0U);
  EXPECT_EQ(m.product_code, 0x191U);
  EXPECT_EQ(m.tpdo, 1U);
  EXPECT_EQ(m.tpdo_id, 0x185U);
  EXPECT_EQ(m.inputs_bit, 0U);
  EXPECT_EQ(m.rpdo, 2U);
  EXPECT_EQ(m.rpdo_id, 0x305U);
  EXPECT_EQ(m.output_bit, 32U);  // the third of four 16-bit outputs
  EXPECT_EQ(m.output_bits, 16U);
  EXPECT_EQ(m.rpdo_bytes, 8);
  EXPECT_TRUE(m.output_signed);
  EXPECT_EQ(m.objects, Cia401Objects{});  // every object abcd writes, 0x6444 an INTEGER32
  // Every object of the file is the emulator's, with its type and access.
  Cia401Device device({5});
  device.power_on(0.0);
  for (const auto& [address, entry] : device.dictionary().entries()) {
    const EdsEntry* e = eds.find(address.first, address.second);
    ASSERT_NE(e, nullptr) << std::hex << address.first << " sub " << int{address.second};
    EXPECT_EQ(bits_of(e->type), entry.bit_length() <= 32 ? entry.bit_length() : 0U);
  }
}

TEST(Eds, ACouplerWithTwoOutputsInRpdo1GuardingOnlyAndInteger16ErrorValues) {
  const Cia401Module m = cia401_module(Eds::load(kCouplerEds), 3, 2);
  EXPECT_EQ(m.vendor_id, 0xABCDU);
  EXPECT_EQ(m.product_code, 0x750U);
  EXPECT_EQ(m.product_name, "2 AO / 8 DI coupler");
  EXPECT_EQ(m.tpdo_id, 0x183U);
  EXPECT_EQ(m.rpdo, 1U);
  EXPECT_EQ(m.rpdo_id, 0x203U);
  EXPECT_EQ(m.output_bit, 16U);
  EXPECT_EQ(m.rpdo_bytes, 4);
  EXPECT_EQ(m.output_low, 0);
  EXPECT_EQ(m.output_high, 27648);
  EXPECT_TRUE(m.objects.tpdo_event_timer);
  EXPECT_FALSE(m.objects.rpdo_deadline);
  EXPECT_FALSE(m.objects.error_behaviour);
  EXPECT_FALSE(m.objects.heartbeat_producer);
  EXPECT_FALSE(m.objects.store);
  EXPECT_TRUE(m.objects.error_value_16bit);

  // The boot writes only what the module has, the error value as the INTEGER16 it is.
  Cia401Setup setup;
  setup.tpdo = m.tpdo;
  setup.rpdo = m.rpdo;
  setup.objects = m.objects;
  setup.heartbeat = 0.1;
  setup.store = true;
  setup.analog_faults = {{2, 13824}};
  std::string plan;
  for (const ObjectWrite& w : cia401_configuration(setup)) plan += w.describe() + "\n";
  EXPECT_EQ(plan,
            "0x1800 sub 2 = 255 (u8): TPDO1 transmission type: on change and event timer\n"
            "0x1800 sub 5 = 100 (u16): TPDO1 event timer, ms\n"
            "0x6443 sub 2 = 1 (u8): analog output 2 error mode: take the error value\n"
            "0x6444 sub 2 = 13824 (i16): analog output 2 error value\n");
  EXPECT_EQ(analog_error_value(2, 13824, m.objects).value, (std::vector<std::uint8_t>{0x00, 0x36}));
  EXPECT_EQ(analog_error_value(2, 40000, m.objects).number(), 32767);  // clamped to its type
  Cia401Objects unsigned16 = m.objects;
  unsigned16.error_value_unsigned = true;
  EXPECT_EQ(analog_error_value(2, 40000, unsigned16).number(), 40000);
  EXPECT_EQ(analog_error_value(2, -5, unsigned16).number(), 0);
}

// The coupler's text with `from` replaced by `to` (once).
std::string coupler_with(const std::string& from, const std::string& to) {
  std::string text = slurp(kCouplerEds);
  const std::size_t at = text.find(from);
  EXPECT_NE(at, std::string::npos) << from;
  if (at != std::string::npos) text.replace(at, from.size(), to);
  return text;
}

int line_of(const std::string& text, const std::string& what) {
  const std::size_t at = text.find(what);
  return 1 + static_cast<int>(std::count(text.begin(), text.begin() + static_cast<long>(at), '\n'));
}

TEST(Eds, AMalformedOrContradictoryFileNamesTheFileTheLineAndTheKey) {
  const std::string coupler = slurp(kCouplerEds);
  const int device_info = line_of(coupler, "[DeviceInfo]");
  EXPECT_EQ(error_of(coupler_with("VendorName=Example Automation", "VendorName")),
            "m.eds:" + std::to_string(device_info + 1) +
                ": neither a [section] nor key=value: 'VendorName'");
  EXPECT_EQ(error_of(coupler_with("ProductNumber=0x00000750", "ProductNumber=0x7G0")),
            "m.eds:" + std::to_string(device_info + 4) +
                ": [DeviceInfo] ProductNumber: '0x7G0' is not a number");
  EXPECT_EQ(
      error_of(coupler_with("ProductName=2 AO / 8 DI coupler", "ProductName=x\nproductname=y")),
      "m.eds:" + std::to_string(device_info + 4) +
          ": [DeviceInfo] productname: given twice (first on line " +
          std::to_string(device_info + 3) + ")");
  EXPECT_EQ(error_of(coupler_with("SupportedObjects=10", "SupportedObjects=11")),
            "m.eds:" + std::to_string(line_of(coupler, "[OptionalObjects]")) +
                ": [OptionalObjects] SupportedObjects: says 11 objects, the section lists 10");
  const int rpdo_map = line_of(coupler, "[1600]");
  EXPECT_EQ(error_of(coupler_with("[1600]\nParameterName=Receive PDO 1 mapping\nObjectType=0x9\n"
                                  "SubNumber=3",
                                  "[1600]\nParameterName=Receive PDO 1 mapping\nObjectType=0x9\n"
                                  "SubNumber=4")),
            "m.eds:" + std::to_string(rpdo_map) +
                ": [1600] SubNumber: says 4 sub-objects, the "
                "file has 3");
  const int mapped = line_of(coupler, "[1600sub2]");
  EXPECT_EQ(error_of(coupler_with("DefaultValue=0x64110210", "DefaultValue=0x64110310")),
            "m.eds:" + std::to_string(mapped) +
                ": [1600sub2]: maps 0x6411 sub 3, which the file does not describe");
  EXPECT_EQ(error_of(coupler_with("DefaultValue=0x64110210", "DefaultValue=0x64110208")),
            "m.eds:" + std::to_string(mapped) +
                ": [1600sub2]: maps 8 bits of 0x6411 sub 2, which has 16");
  EXPECT_EQ(error_of(coupler_with("DataType=0x0003\nAccessType=rw\nDefaultValue=0\nLowLimit=0",
                                  "DataType=0x0003\nAccessType=rx\nDefaultValue=0\nLowLimit=0")),
            "m.eds:" + std::to_string(line_of(coupler, "[6411sub1]") + 4) +
                ": [6411sub1] AccessType: 'rx' is none of ro, wo, rw, rwr, rww, const");
  EXPECT_EQ(error_of(coupler_with("7=0x6000", "7=0x6001")),
            "m.eds:" + std::to_string(line_of(coupler, "7=0x6000")) +
                ": [OptionalObjects] 7: 0x6001 has no section [6001]");
  EXPECT_EQ(error_of(coupler_with("[DeviceInfo]", "[DeviceInfos]")),
            "m.eds:1: [DeviceInfo]: missing: every EDS has one (CiA 306)");
  EXPECT_EQ(error_of("[DeviceInfo]\nProductName=x\n[MandatoryObjects]\nSupportedObjects=0\n"
                     "[6000]\nParameterName=a\nDataType=0x0005\nAccessType=ro\n"),
            "m.eds:1: [MandatoryObjects]: missing: the file describes no object");
  // Well formed, but no loop can run on it.
  EXPECT_EQ(error_of(coupler_with("DefaultValue=0x60000108", "DefaultValue=0x00050008")),
            "m.eds:" + std::to_string(line_of(coupler, "[6000sub1]")) +
                ": [6000sub1]: no TPDO maps the switches' input byte");
  EXPECT_EQ(error_of(coupler_with("DefaultValue=$NODEID+0x200", "DefaultValue=0x80000200")),
            "m.eds:" + std::to_string(line_of(coupler, "[1400sub1]")) +
                ": [1400sub1]: the PDO is not valid by default (bit 31): abcd does not "
                "enable PDOs");
  EXPECT_EQ(error_of(coupler_with("DefaultValue=$NODEID+0x200", "DefaultValue=0x20000200")),
            "m.eds:" + std::to_string(line_of(coupler, "[1400sub1]")) +
                ": [1400sub1]: the PDO's COB-ID 0x20000200 is not an 11-bit identifier, which "
                "abcd's CANopen side uses");
  EXPECT_NE(error_of("junk\n").find("m.eds:1: "), std::string::npos);
  // What vendors' files hold beside the objects abcd uses is taken as it is: a UTF-8 BOM, a
  // DOMAIN object, a 64-bit type.
  std::string vendor =
      "\xEF\xBB\xBF" + coupler_with("10=0x6444", "10=0x6444\n11=0x1F50\n12=0x2000");
  vendor =
      std::string(vendor).replace(vendor.find("SupportedObjects=10"), 19, "SupportedObjects=12");
  vendor +=
      "\n[1F50]\nParameterName=Program data\nObjectType=0x2\nDataType=0x000F\n"
      "AccessType=rw\n\n[2000]\nParameterName=Operating hours\nObjectType=0x7\n"
      "DataType=0x001B\nAccessType=ro\nDefaultValue=0\n";
  EXPECT_EQ(error_of(vendor), "");
  EXPECT_THROW((void)Eds::load("/nonexistent.eds"), EdsError);
}

}  // namespace
}  // namespace abcd::canopen

namespace abcd::canopen {
namespace {

std::string profile_eds(Cia401Profile profile) {
  return ABCD_SOURCE_DIR "/tests/eds/" + with_profile(Cia401Options{}, profile).eds_file_name;
}

TEST(Eds, EachEmulatorProfilesEdsInTestsIsTheOneItWrites) {
  for (const Cia401Profile profile : {Cia401Profile::kNoDeadline, Cia401Profile::kGuardingOnly}) {
    Cia401Device device(with_profile(Cia401Options{}, profile));
    device.power_on(0.0);
    EXPECT_EQ(device.eds(), testing::slurp(profile_eds(profile)))
        << "run: abcd-plant --eds --profile " << enum_name(profile) << " > "
        << profile_eds(profile);
  }
}

TEST(Eds, TheProfilesSayHowTheModuleCanFailSafe) {
  const Cia401Objects no_deadline =
      cia401_module(Eds::load(profile_eds(Cia401Profile::kNoDeadline)), 1, 1).objects;
  EXPECT_FALSE(no_deadline.rpdo_deadline);
  EXPECT_TRUE(no_deadline.heartbeat_producer);
  EXPECT_EQ(no_deadline.heartbeat_consumer_entries, 1);
  EXPECT_EQ(no_deadline.heartbeat_consumer_type, ObjectType::kUnsigned32);
  EXPECT_FALSE(no_deadline.node_guarding);
  const Cia401Objects guarding =
      cia401_module(Eds::load(profile_eds(Cia401Profile::kGuardingOnly)), 1, 1).objects;
  EXPECT_FALSE(guarding.rpdo_deadline);
  EXPECT_FALSE(guarding.heartbeat_producer);
  EXPECT_EQ(guarding.heartbeat_consumer_entries, 0);
  EXPECT_TRUE(guarding.node_guarding);
  EXPECT_EQ(guarding.guard_time_type, ObjectType::kUnsigned16);
  EXPECT_EQ(guarding.life_time_factor_type, ObjectType::kUnsigned8);
}

TEST(Eds, ASupervisionObjectOfAnotherTypeNamesTheFileTheLineAndTheKey) {
  const std::string text = testing::slurp(profile_eds(Cia401Profile::kNoDeadline));
  const std::string section = "[1016sub1]";
  const std::size_t at = text.find(section);
  ASSERT_NE(at, std::string::npos);
  std::string changed = text;
  const std::size_t type = changed.find("DataType=0x0007", at);
  ASSERT_NE(type, std::string::npos);
  changed.replace(type, 15, "DataType=0x0006");
  const int line =
      1 + static_cast<int>(std::count(text.begin(), text.begin() + static_cast<long>(at), '\n'));
  try {
    (void)cia401_module(Eds::parse(changed, "m.eds"), 1, 1);
    ADD_FAILURE() << "accepted";
  } catch (const EdsError& e) {
    EXPECT_EQ(std::string(e.what()), "m.eds:" + std::to_string(line) +
                                         ": [1016sub1]: DataType: CiA 301 gives it an UNSIGNED32");
  }
}

}  // namespace
}  // namespace abcd::canopen
