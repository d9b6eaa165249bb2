// The robot MJCF compiled into the library (a copy of models/ubot5.xml made at configure
// time), so that the library and the command line work from any folder.
#pragma once

#include <string_view>

namespace cml::sim {

std::string_view BuiltinModelXml();

}  // namespace cml::sim
