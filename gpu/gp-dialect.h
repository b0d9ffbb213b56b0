/*
 * gp-dialect.h - the few words in which the GPU pipeline (gp-pipeline.h)
 * is written, so that one text compiles as CUDA (nvcc, NVRTC) and as
 * OpenCL C 1.2.
 *
 *   MPR__GP_KERNEL          a kernel (CUDA: extern "C" __global__)
 *   MPR__G / MPR__L         address spaces: device memory, group (shared)
 *                           memory; empty in CUDA
 *   MPR__PC                 the frame's parameters (OpenCL __constant)
 *   MPR__DEV                a device function (always inlined)
 *   MPR__BARRIER()          barrier of the group, ordering group and
 *                           device memory accesses of its threads
 *   MPR__LID(), MPR__LSIZE(), MPR__GROUP(), MPR__NGROUPS()
 *   MPR__ATOM_ADD/OR/MAX    32-bit atomics on device or group memory
 *   MPR__ATOM_ADD64/MAX64   64-bit atomics on device memory
 *   MPR__POPC(x)            set bits of a 32-bit word
 *   MPR__U2(x, y)           a uint2 (MPR__U4(x, y, z, w): a uint4)
 *
 * Every thread of a group reaches every barrier. A loop whose body holds
 * a barrier also ends its body with one: PoCL (which runs the OpenCL
 * build on CPUs, in CI) otherwise mis-runs the code between the last
 * barrier and the loop's end.
 *
 * The group is one-dimensional everywhere. CUDA-only fast paths (warp
 * shuffles and ballots) sit behind MPR__GP_CUDA; everything has a generic
 * path that the OpenCL build uses, so PoCL runs the same algorithm.
 */
#ifndef MPR_GP_DIALECT_H
#define MPR_GP_DIALECT_H

#if defined(__OPENCL_VERSION__)

#pragma OPENCL EXTENSION cl_khr_int64_base_atomics : enable
#pragma OPENCL EXTENSION cl_khr_int64_extended_atomics : enable
#define MPR__GP_KERNEL __kernel
#define MPR__G __global
#define MPR__L __local
/* The frame's parameters: a __constant buffer of their own, or (built
 * with -DMPR__GP_PARAMS_GLOBAL=1, tuning params=1) read from the arena's
 * start in device memory, as the CUDA build reads them. */
#if defined(MPR__GP_PARAMS_GLOBAL) && MPR__GP_PARAMS_GLOBAL
#  define MPR__PC __global const
#else
#  define MPR__PC __constant
#endif
#define MPR__DEV static inline
#define MPR__BARRIER() barrier(CLK_LOCAL_MEM_FENCE | CLK_GLOBAL_MEM_FENCE)
#define MPR__LID() ((uint32_t)get_local_id(0))
#define MPR__LSIZE() ((uint32_t)get_local_size(0))
#define MPR__GROUP() ((uint32_t)get_group_id(0))
#define MPR__NGROUPS() ((uint32_t)get_num_groups(0))
#define MPR__ATOM_ADD(p, v) atomic_add((p), (v))
#define MPR__ATOM_OR(p, v) atomic_or((p), (v))
#define MPR__ATOM_MAX(p, v) atomic_max((p), (v))
#define MPR__ATOM_ADD64(p, v) atom_add((p), (v))
#define MPR__ATOM_MAX64(p, v) atom_max((p), (v))
#define MPR__POPC(x) popcount((uint)(x))
#define MPR__U2(x, y) ((uint2)((x), (y)))
#define MPR__U4(x, y, z, w) ((uint4)((x), (y), (z), (w)))
#define MPR__F2(x, y) ((float2)((x), (y)))
#define MPR__D2(x, y) ((double2)((x), (y)))
#define MPR__F4(x, y, z, w) ((float4)((x), (y), (z), (w)))
#define MPR__D4(x, y, z, w) ((double4)((x), (y), (z), (w)))
#define MPR__GP_DOUBLE4 double4
/* Dynamic group memory arrives as the kernel's last argument, declared
 * as 16-byte vectors so that the driver aligns it for the widest access
 * (uint4, double2) the kernels make there; used as bytes. */
#if defined(MPR__GP_SMEM_BYTES) && MPR__GP_SMEM_BYTES
/* (test only, bench/cl-diag: the old byte declaration, which NVIDIA's
 * driver aligns for bytes: its frames fault) */
#  define MPR__SMEM_PARAM , __local uchar *mpr__smem4
#else
#  define MPR__SMEM_PARAM , __local uint4 *mpr__smem4
#endif
#define MPR__SMEM_DECL
#define MPR__SMEM ((__local uchar *)mpr__smem4)

#elif defined(__CUDACC__)

#define MPR__GP_CUDA 1
#define MPR__GP_KERNEL extern "C" __global__
#define MPR__G
#define MPR__L
#define MPR__PC const
#define MPR__DEV static __device__ __forceinline__
#define MPR__BARRIER() __syncthreads()
#define MPR__LID() ((uint32_t)threadIdx.x)
#define MPR__LSIZE() ((uint32_t)blockDim.x)
#define MPR__GROUP() ((uint32_t)blockIdx.x)
#define MPR__NGROUPS() ((uint32_t)gridDim.x)
#define MPR__ATOM_ADD(p, v) atomicAdd((p), (v))
#define MPR__ATOM_OR(p, v) atomicOr((p), (v))
#define MPR__ATOM_MAX(p, v) atomicMax((p), (v))
#define MPR__ATOM_ADD64(p, v) atomicAdd((unsigned long long *)(p), (unsigned long long)(v))
#define MPR__ATOM_MAX64(p, v) atomicMax((unsigned long long *)(p), (unsigned long long)(v))
#define MPR__POPC(x) __popc(x)
#define MPR__U2(x, y) make_uint2((x), (y))
#define MPR__U4(x, y, z, w) make_uint4((x), (y), (z), (w))
#define MPR__F2(x, y) make_float2((x), (y))
#define MPR__D2(x, y) make_double2((x), (y))
#define MPR__F4(x, y, z, w) make_float4((x), (y), (z), (w))
/* (CUDA 13 deprecates double4 for its ambiguous alignment.) */
typedef struct __align__(16) mpr__gp_double4 { double x, y, z, w; } mpr__gp_double4;
static __device__ __forceinline__ mpr__gp_double4 mpr__gp_make_d4(double x, double y, double z, double w) {
    mpr__gp_double4 r;
    r.x = x; r.y = y; r.z = z; r.w = w;
    return r;
}
#define MPR__D4(x, y, z, w) mpr__gp_make_d4((x), (y), (z), (w))
#define MPR__GP_DOUBLE4 mpr__gp_double4
#define MPR__SMEM_PARAM
#define MPR__SMEM_DECL extern __shared__ __align__(16) unsigned char mpr__smem[];
#define MPR__SMEM mpr__smem

#else
#error "gp-dialect.h is for device compilers (CUDA or OpenCL C)"
#endif

/* The barrier between two waves of the root's schedule: only where a wave
 * ends (the condition is the same for every thread of the group). Built
 * with -DMPR__GP_UNIFORM_BARRIERS=1, a barrier after every step instead,
 * with no condition around it (a variant for OpenCL compilers that
 * mishandle uniform conditional barriers: bench/cl-diag). */
#if defined(MPR__GP_UNIFORM_BARRIERS) && MPR__GP_UNIFORM_BARRIERS
#  define MPR__GP_WAVE_BARRIER(cond) MPR__BARRIER()
#else
#  define MPR__GP_WAVE_BARRIER(cond) do { if (cond) MPR__BARRIER(); } while (0)
#endif

/* Every kernel: the arena (all device buffers of the backend, one
 * allocation), the frame's parameters, dynamic group memory. */
#define MPR__KERNEL_ARGS MPR__G uint8_t *arena, MPR__PC mpr__gp_params *P MPR__SMEM_PARAM

#endif /* MPR_GP_DIALECT_H */
