import os
import pathlib

ROOT = pathlib.Path(__file__).resolve().parents[1]
os.environ.setdefault("WARP_VORTEX_KERNEL_CACHE", str(ROOT / ".warp_cache"))
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

from hypothesis import settings  # noqa: E402

settings.register_profile("warp", max_examples=25, deadline=None)
settings.load_profile("warp")
