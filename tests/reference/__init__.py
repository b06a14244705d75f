"""The slow plain-Python twins and independent references the kernels are tested against:
naive (every kernel's twin), naive_normals (the numpy the normal kernels replaced),
reference_renderer (a brute-force renderer) and exact_raster (exact rational coverage)."""
