"""Static cost of the compiled CUDA kernels, without a GPU: SASS instructions, registers, spill stack.

Builds a kernel's module ahead of time for sm_90 with Warp's NVRTC (no driver
needed) and reads the cubin's ELF: each kernel's ``.text.<name>`` section
holds its SASS (16 bytes an instruction on sm_90), and the cubin-wide
``.nv.info`` section gives, per function symbol, ``EIATTR_REGCOUNT`` (registers
per thread) and ``EIATTR_FRAME_SIZE`` (per-thread stack frame (non-zero: registers
spilled to local memory).  Static counts after unrolling, not a profile: a
proxy to compare kernel variants before spending GPU time.

    python3 benchmarks/cubin_stats.py [N ...]          # register RK4, RPY + repulsion (m = 12 compiled in)
    python3 benchmarks/cubin_stats.py --lanes [N ...]  # lane RK4, RPY + repulsion (N:K for K lanes a sphere)
"""

import struct
import sys
import tempfile

import warp as wp

EIATTR_FRAME_SIZE = 0x11
EIATTR_REGCOUNT = 0x2F
EIFMT_SVAL = 0x04


def _sections(blob: bytes):
    shoff, = struct.unpack_from("<Q", blob, 0x28)
    shentsize, shnum, shstrndx = struct.unpack_from("<HHH", blob, 0x3A)
    heads = [struct.unpack_from("<IIQQQQIIQQ", blob, shoff + i * shentsize) for i in range(shnum)]
    names_off = heads[shstrndx][4]

    def name(off):
        end = blob.index(b"\0", names_off + off)
        return blob[names_off + off:end].decode()

    return {name(h[0]): h for h in heads}


def _global_attributes(blob: bytes, sections: dict) -> dict:
    """{(attribute, symbol index): value} of the cubin-wide ``.nv.info`` section."""
    head = sections[".nv.info"]
    off, end, attrs = head[4], head[4] + head[5], {}
    while off < end:
        fmt, attr, size = struct.unpack_from("<BBH", blob, off)
        if fmt != EIFMT_SVAL:
            off += 4
            continue
        if size == 8:
            symbol, value = struct.unpack_from("<II", blob, off + 4)
            attrs[attr, symbol] = value
        off += 4 + size
    return attrs


def cubin_stats(path: str) -> dict:
    """{kernel name: {"instructions", "registers", "frame_bytes"}} of one sm_90 cubin."""
    blob = open(path, "rb").read()
    sections = _sections(blob)
    attrs = _global_attributes(blob, sections)
    stats = {}
    for sec, head in sections.items():
        if sec.startswith(".text."):
            symbol = head[7] & 0xFFFFFF
            stats[sec[len(".text."):]] = {"instructions": head[5] // 16,
                                          "registers": attrs.get((EIATTR_REGCOUNT, symbol), -1),
                                          "frame_bytes": attrs.get((EIATTR_FRAME_SIZE, symbol), -1)}
    return stats


def kernel_stats(kernel) -> dict:
    """:func:`cubin_stats` of the sm_90 build of ``kernel``'s module."""
    with tempfile.TemporaryDirectory() as tmp:
        paths = wp.compile_aot_module(kernel.module, arch=90, module_dir=tmp, use_ptx=False)
        return {k: v for p in paths for k, v in cubin_stats(str(p)).items() if "cuda_kernel_forward" in k}


if __name__ == "__main__":
    wp.config.quiet = True
    from warp_vortex.device.layouts.lanes import lanes_rk4
    from warp_vortex.device.layouts.registers import register_rk4

    args = sys.argv[1:]
    lanes = "--lanes" in args
    for spec in [a for a in args if a != "--lanes"] or ["3", "8"]:
        n, split = (int(v) for v in (spec + ":1").split(":")[:2])
        for precision in ("float64", "float32"):
            kernel = (lanes_rk4(precision, "rpy", True, n, split).kernel if lanes
                      else register_rk4(precision, "rpy", True, n, 12))
            for name, s in kernel_stats(kernel).items():
                print(f"N={n:2d} K={split} {precision}: {s['instructions']} SASS instructions, "
                      f"{s['registers']} registers, "
                      f"{s['frame_bytes']} B stack frame  ({name[:40]})")
