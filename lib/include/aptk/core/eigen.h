// Eigen as aptk's binary interface needs it: every translation unit that shares Eigen
// objects with aptk must agree on their alignment, whatever instruction set it is
// compiled for. aptk fixes Eigen's maximum alignment at 32 bytes (what AVX needs; SSE-only
// code is ABI compatible with it, as Eigen documents), exports EIGEN_MAX_ALIGN_BYTES=32
// with its CMake targets and in aptk.pc, defines it here when a consumer has not, and
// refuses to compile against an Eigen configured otherwise (an Eigen header included
// first without the definition): a mismatch would crash or mis-compute at run time.
#pragma once

#ifndef EIGEN_MAX_ALIGN_BYTES
#define EIGEN_MAX_ALIGN_BYTES 32
#endif

#include <Eigen/Core>

#if EIGEN_MAX_ALIGN_BYTES != 32
#error "aptk needs EIGEN_MAX_ALIGN_BYTES=32: include aptk's headers before Eigen's, or compile with the flags of `pkg-config --cflags aptk` (CMake's aptk:: targets set them)"
#endif
