// CiA 301's frame-level vocabulary under the canopen layer's names: the facts themselves are
// abcd::protocol's (include/abcd/protocol/).
#pragma once

#include "abcd/protocol/cia301.hpp"
#include "abcd/protocol/identifiers.hpp"

namespace abcd::canopen {

using protocol::NodeId;

using protocol::emcy_id;
using protocol::heartbeat_id;
using protocol::kEmcyBase;
using protocol::kHeartbeatBase;
using protocol::kNmtId;
using protocol::kRpdo1Base;
using protocol::kRpdo2Base;
using protocol::kSdoRxBase;
using protocol::kSdoTxBase;
using protocol::kTpdo1Base;
using protocol::kTpdo2Base;
using protocol::sdo_request_id;
using protocol::sdo_response_id;

using protocol::nmt_state_from;
using protocol::NmtCommand;
using protocol::NmtState;
using protocol::to_string;

namespace sdo = protocol::sdo;
namespace emcy = protocol::emcy;

}  // namespace abcd::canopen
