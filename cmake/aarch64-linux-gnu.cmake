# Cross-building for arm64 (the usual edge-gateway CPU) with Debian's cross toolchain
# (g++-aarch64-linux-gnu) against a sysroot of Debian's arm64 packages, which
# scripts/cross-test-arm64 makes. Tests run under qemu-user.
#   cmake -DCMAKE_TOOLCHAIN_FILE=cmake/aarch64-linux-gnu.cmake -DABCD_SYSROOT=DIR ...
set(CMAKE_SYSTEM_NAME Linux)
set(CMAKE_SYSTEM_PROCESSOR aarch64)
set(CMAKE_C_COMPILER aarch64-linux-gnu-gcc)
set(CMAKE_CXX_COMPILER aarch64-linux-gnu-g++)
# GCC's notes that the arm64 ABI of some pair arguments changed in GCC 10 concern code
# compiled by older compilers; nothing here is.
set(CMAKE_CXX_FLAGS_INIT -Wno-psabi)
# try_compile projects read this file again: they get the sysroot passed on.
list(APPEND CMAKE_TRY_COMPILE_PLATFORM_VARIABLES ABCD_SYSROOT)
if(NOT ABCD_SYSROOT)
  message(FATAL_ERROR "ABCD_SYSROOT: the arm64 sysroot (scripts/cross-test-arm64 makes one)")
endif()
set(CMAKE_SYSROOT ${ABCD_SYSROOT})
set(CMAKE_FIND_ROOT_PATH ${ABCD_SYSROOT})
set(CMAKE_FIND_ROOT_PATH_MODE_PROGRAM NEVER)
set(CMAKE_FIND_ROOT_PATH_MODE_LIBRARY ONLY)
set(CMAKE_FIND_ROOT_PATH_MODE_INCLUDE ONLY)
set(CMAKE_FIND_ROOT_PATH_MODE_PACKAGE ONLY)
set(CMAKE_CROSSCOMPILING_EMULATOR qemu-aarch64 -L ${ABCD_SYSROOT})
# pkg-config must read the sysroot's .pc files and prefix their paths with it.
set(ENV{PKG_CONFIG_LIBDIR}
    "${ABCD_SYSROOT}/usr/lib/aarch64-linux-gnu/pkgconfig:${ABCD_SYSROOT}/usr/share/pkgconfig")
set(ENV{PKG_CONFIG_SYSROOT_DIR} ${ABCD_SYSROOT})
