// The version of the C++ core, from the compile definition AGV_VERSION (CMakeLists.txt takes it
// from pyproject.toml).
#include <agv/version.hpp>

namespace agv {

const char* version() noexcept { return AGV_VERSION; }

}  // namespace agv
