"""The lighting grid: SH lighting of many spherical lights through the generated kernels
(:mod:`.lighting`), the strategies each named once (:mod:`.strategies`), cell interpolation
(:mod:`.interpolation`), the NumPy oracle builder (:mod:`.grid`), the C++ builder behind the same
interface (:mod:`.native_grid`), the flat buffers the lookups read (:mod:`.packed`) and the C++
lookup in the extension with its cost per pixel (:mod:`.lookup`)."""
