// The interface every controller of the project offers to the loop that drives it.
//
// A controller is a reactive state machine. It owns no clock, socket, thread or file: the
// caller feeds it switch changes and deadline wake-ups with their time, reads the output it
// wants applied, and wakes it again no later than next_deadline().
#pragma once

#include "abcd/core/types.hpp"

namespace abcd::control {

class Controller {
 public:
  Controller() = default;
  Controller(const Controller&) = default;
  Controller& operator=(const Controller&) = default;
  Controller(Controller&&) = default;
  Controller& operator=(Controller&&) = default;
  virtual ~Controller() = default;

  // Power-up at time t with the switch states seen then.
  virtual void start(Seconds t, SwitchState switches) = 0;
  // Called whenever the switch states change, with the time of the change.
  virtual void on_switches(Seconds t, SwitchState switches) = 0;
  // Called at (or after) next_deadline().
  virtual void on_deadline(Seconds t) = 0;
  // The continuous level, for the one baseline that has such a sensor; binary controllers
  // ignore it.
  virtual void observe_level(double /*level*/) {}

  [[nodiscard]] virtual Seconds next_deadline() const = 0;
  [[nodiscard]] virtual double output() const = 0;
};

}  // namespace abcd::control
