// A fixture for tools/check_layers.py: the emulator reaching up into the controller.
#include "telementor/core/clock.hpp"
#include "telementor/hrtc/servo.hpp"
