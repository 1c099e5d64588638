// The version of the C++ core: pyproject.toml's, given to the build (see CMakeLists.txt).
#pragma once

namespace agv {

//! The project's version ("0.1.0"), the one pyproject.toml holds.
const char* version() noexcept;

}  // namespace agv
