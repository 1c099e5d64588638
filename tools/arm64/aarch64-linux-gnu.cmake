# CMake toolchain: Debian's aarch64 cross compiler (g++-aarch64-linux-gnu) against an arm64 Debian
# root used as sysroot, with qemu-aarch64-static running the test programs (gtest discovery, ctest).
# The root defaults to build/arm64/root; set AGV_ARM64_ROOT (cache or environment) to use another.
set(CMAKE_SYSTEM_NAME Linux)
set(CMAKE_SYSTEM_PROCESSOR aarch64)

if(NOT AGV_ARM64_ROOT)
  if(DEFINED ENV{AGV_ARM64_ROOT})
    set(AGV_ARM64_ROOT "$ENV{AGV_ARM64_ROOT}")
  else()
    get_filename_component(AGV_ARM64_ROOT "${CMAKE_CURRENT_LIST_DIR}/../../build/arm64/root"
                           ABSOLUTE)
  endif()
endif()
if(NOT EXISTS "${AGV_ARM64_ROOT}/usr/lib/aarch64-linux-gnu")
  message(FATAL_ERROR "AGV_ARM64_ROOT=${AGV_ARM64_ROOT} is not an arm64 Debian root")
endif()
# try_compile projects read this file again: pass the root on to them.
list(APPEND CMAKE_TRY_COMPILE_PLATFORM_VARIABLES AGV_ARM64_ROOT)

set(CMAKE_C_COMPILER aarch64-linux-gnu-gcc)
set(CMAKE_CXX_COMPILER aarch64-linux-gnu-g++)
set(CMAKE_SYSROOT "${AGV_ARM64_ROOT}")
set(CMAKE_LIBRARY_ARCHITECTURE aarch64-linux-gnu)

# Libraries, headers and CMake packages from the root only; build tools from the host.
set(CMAKE_FIND_ROOT_PATH "${AGV_ARM64_ROOT}")
set(CMAKE_FIND_ROOT_PATH_MODE_PROGRAM NEVER)
set(CMAKE_FIND_ROOT_PATH_MODE_LIBRARY ONLY)
set(CMAKE_FIND_ROOT_PATH_MODE_INCLUDE ONLY)
set(CMAKE_FIND_ROOT_PATH_MODE_PACKAGE ONLY)

# The libraries' own dependencies (OpenCV's) are resolved inside the root at link time too.
set(CMAKE_EXE_LINKER_FLAGS_INIT "-Wl,-rpath-link,${AGV_ARM64_ROOT}/usr/lib/aarch64-linux-gnu")

set(CMAKE_CROSSCOMPILING_EMULATOR qemu-aarch64-static -L "${AGV_ARM64_ROOT}")
