// SOKUDO_TARGET_CLONES: compiles a hot loop twice, for AVX2 and for the x86-64 baseline (SSE2),
// and picks one at load time by the CPU (GCC/clang target_clones, an ifunc): the binary stays
// portable and the loop is vectorised with the wider unsigned min/max and compares AVX2 has
// (SSE2 has no pminuw/pmaxuw). Measured on a 64 KiB u16 chunk: min/max 0.32 -> 0.04 ns/voxel.
// Elsewhere (other CPUs, compilers without the attribute) it is empty.
#pragma once

#if defined(__x86_64__) && defined(__linux__) && (defined(__GNUC__) || defined(__clang__)) && \
    !defined(SOKUDO_NO_TARGET_CLONES)
#define SOKUDO_TARGET_CLONES __attribute__((target_clones("avx2", "default")))
#else
#define SOKUDO_TARGET_CLONES
#endif
