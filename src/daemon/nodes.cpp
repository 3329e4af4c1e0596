#include "abcd/daemon/nodes.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>

namespace abcd::daemon {
namespace {

std::optional<std::uint8_t> communication_error(CommunicationErrorBehaviour behaviour) {
  if (behaviour == CommunicationErrorBehaviour::kLeave) return std::nullopt;
  return static_cast<std::uint8_t>(behaviour);
}

// What the node's boot writes, for the loops and pumps on it.
canopen::NodeManagerConfig manager_config(const DaemonConfig& config, const NodePlan& plan) {
  const LoopConfig& first =
      config.loops[plan.loops.empty() ? plan.pumps.front().loop : plan.loops.front()];
  const CanopenConfig& c = plan.settings;
  canopen::Cia401Setup setup;
  if (c.module) {
    setup.tpdo = c.module->tpdo;
    setup.rpdo = c.module->rpdo;
    setup.objects = c.module->objects;
  }
  setup.switch_cycle = first.switch_cycle;
  setup.rpdo_deadline = c.rpdo_deadline;
  setup.communication_error = communication_error(c.communication_error);
  // A station's other pumps stand still while abcd is gone: its first pump holds the level.
  const auto stand_still = [&setup](const LoopConfig& loop, const PumpWiring& pump) {
    setup.analog_faults.push_back({static_cast<std::uint8_t>(pump.analog_output),
                                   raw_output(pump.output, loop.params.actuator.min)});
  };
  for (const std::size_t i : plan.loops) {
    const LoopConfig& loop = config.loops[i];
    setup.analog_faults.push_back({static_cast<std::uint8_t>(loop.canopen->analog_output),
                                   raw_output(loop.pump, loop.params.safe_output)});
    for (std::size_t p = 1; p < loop.pumps.size(); ++p) {
      const PumpWiring& pump = loop.pumps[p];
      if (pump.analog_output != 0 && !pump.module) stand_still(loop, pump);
    }
  }
  for (const StationPump& on : plan.pumps) {
    stand_still(config.loops[on.loop], config.loops[on.loop].pumps[on.pump]);
  }
  // Watching only, abcd writes nothing: the heartbeat time is the other master's choice, and
  // one derived from abcd's setting would take every heartbeat for a late one.
  if (c.nmt_master) {
    setup.heartbeat = c.heartbeat;
    if (config.canopen.heartbeat_ms > 0) {
      setup.master_heartbeat =
          canopen::MasterHeartbeat{static_cast<std::uint8_t>(config.canopen.node_id),
                                   config.canopen.consumer_time_ms / 1000.0};
    }
    setup.guarding =
        canopen::NodeGuarding{c.guard_time, static_cast<std::uint8_t>(c.life_time_factor)};
  }
  setup.extra = c.writes;
  setup.store = c.store;

  canopen::NodeManagerConfig m;
  m.node = static_cast<canopen::NodeId>(c.node);
  m.nmt_commands = c.nmt_master;
  if (c.device_profile != 0) m.device_profile = static_cast<std::uint16_t>(c.device_profile);
  m.vendor_id = c.vendor_id;
  m.product_code = c.product_code;
  m.configuration = canopen::cia401_configuration(setup);
  m.sdo_timeout = c.sdo_timeout;
  return m;
}

}  // namespace

std::int32_t raw_output(const can::Signal& pump, double value) {
  // The write clamps it to the error value's own type (analog_error_value).
  const double raw = std::round((value - pump.offset) / pump.factor);
  if (!std::isfinite(raw)) return 0;
  return static_cast<std::int32_t>(std::clamp(raw, -2147483648.0, 2147483647.0));
}

std::vector<NodePlan> node_plans(const DaemonConfig& config) {
  std::vector<NodePlan> plans;
  const auto plan_of = [&plans](const CanopenConfig& settings) -> NodePlan& {
    const auto known = std::find_if(plans.begin(), plans.end(), [&](const NodePlan& plan) {
      return plan.settings.node == settings.node;
    });
    if (known != plans.end()) return *known;
    return plans.emplace_back(NodePlan{{}, settings, {}, {}});
  };
  for (std::size_t i = 0; i < config.loops.size(); ++i) {
    const auto& canopen = config.loops[i].canopen;
    if (canopen) plan_of(*canopen).loops.push_back(i);
  }
  for (std::size_t i = 0; i < config.loops.size(); ++i) {
    const auto& pumps = config.loops[i].pumps;
    for (std::size_t p = 0; p < pumps.size(); ++p) {
      if (pumps[p].module) plan_of(*pumps[p].module).pumps.push_back({i, p});
    }
  }
  for (NodePlan& plan : plans) plan.manager = manager_config(config, plan);
  return plans;
}

std::string describe_node_plans(const std::vector<NodePlan>& plans, const DaemonConfig& config) {
  std::string text;
  for (const NodePlan& plan : plans) {
    const canopen::NodeManagerConfig& m = plan.manager;
    if (plan.settings.module) text += canopen::describe(*plan.settings.module);
    text += "# node " + std::to_string(m.node) + " (";
    text += plan.loops.empty() ? "pumps" : "loops";
    for (const std::size_t i : plan.loops) text += " " + config.loops[i].params.name;
    for (const StationPump& on : plan.pumps) {
      text += " " + config.loops[on.loop].params.station->pumps[on.pump].name + " of " +
              config.loops[on.loop].params.name;
    }
    text += m.nmt_commands ? "): abcd is its NMT master; at every boot it\n"
                           : "): watched only; another NMT master configures and starts it\n";
    if (!m.nmt_commands) continue;
    if (m.device_profile) {
      text += "#   checks 0x1000 (device profile " + std::to_string(*m.device_profile) + ")\n";
    }
    const auto hex = [](std::uint32_t value) {
      std::array<char, 16> buffer{};
      (void)std::snprintf(buffer.data(), buffer.size(), "0x%08X", value);
      return std::string(buffer.data());
    };
    if (m.vendor_id) text += "#   checks 0x1018 sub 1 (vendor-ID " + hex(*m.vendor_id) + ")\n";
    if (m.product_code) {
      text += "#   checks 0x1018 sub 2 (product code " + hex(*m.product_code) + ")\n";
    }
    for (const canopen::ObjectWrite& w : m.configuration)
      text += "#   writes " + w.describe() + "\n";
    if (m.inputs_subindex) {
      text += "#   reads 0x6000 sub " + std::to_string(*m.inputs_subindex) + " (digital inputs)\n";
    }
    text += "#   sends NMT start\n";
  }
  return text;
}

}  // namespace abcd::daemon
