// Shade the pixels of a packed grid through shh::grid::shade (shh_grid_lookup.hpp), for
// derive/scene/grid/lookup.py (cpp_shade) and tests/test_grid_lookup.py. Compiled per band count:
//   -DSHH_GRID_BANDS=L (and -DSHH_MAX_BANDS=L, so that only the SH kernels up to L are parsed).
//
//   grid_lookup_main float|double THREADS HEADER DOMAIN NODES CORNERS VALUES GRADIENTS TWISTS MATERIALS
//                    GEOMETRY MATERIAL OUT_RGB OUT_COEFFICIENTS OUT_LEAVES
//
// Every file holds one array's raw bytes (derive.scene.grid.packed: int32 for HEADER, NODES, CORNERS and
// MATERIAL, the precision's floats for the others); the outputs are rgb (n, 3), the coefficients
// (n, 3, L*L) and the leaves (n,, int32). Exits 1 with a message on stderr when something is wrong.
#include "shh_grid_lookup.hpp"

#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

#ifndef SHH_GRID_BANDS
#error "compile with -DSHH_GRID_BANDS=L"
#endif

namespace {

[[noreturn]] void fail(const std::string& message) {
    std::fprintf(stderr, "grid_lookup_main: %s\n", message.c_str());
    std::exit(1);
}

template <typename E>
std::vector<E> read(const char* path) {
    std::ifstream in(path, std::ios::binary);
    if (!in) fail(std::string("cannot read ") + path);
    const std::vector<char> bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    if (bytes.size() % sizeof(E) != 0) fail(std::string(path) + ": not a whole number of elements");
    std::vector<E> out(bytes.size() / sizeof(E));
    if (!bytes.empty()) std::memcpy(out.data(), bytes.data(), bytes.size());
    return out;
}

template <typename E>
void write(const char* path, const std::vector<E>& data) {
    std::ofstream out(path, std::ios::binary);
    out.write(reinterpret_cast<const char*>(data.data()), static_cast<std::streamsize>(data.size() * sizeof(E)));
    if (!out) fail(std::string("cannot write ") + path);
}

template <typename T>
int run(unsigned threads, char** files) {
    constexpr int L = SHH_GRID_BANDS;
    const std::vector<std::int32_t> header = read<std::int32_t>(files[0]);
    const std::vector<T> domain = read<T>(files[1]);
    const std::vector<std::int32_t> nodes = read<std::int32_t>(files[2]);
    const std::vector<std::int32_t> corners = read<std::int32_t>(files[3]);
    const std::vector<T> values = read<T>(files[4]);
    const std::vector<T> gradients = read<T>(files[5]);
    const std::vector<T> twists = read<T>(files[6]);
    const std::vector<T> materials = read<T>(files[7]);
    const std::vector<T> geometry = read<T>(files[8]);
    const std::vector<std::int32_t> material = read<std::int32_t>(files[9]);
    if (header.size() != 7 || domain.size() != 6) fail("the header holds 7 ints and the domain 6 values");
    shh::grid::GridView<T> g{};
    for (int a = 0; a < 3; ++a) {
        g.lo[a] = domain[a];
        g.hi[a] = domain[3 + a];
        g.root[a] = header[a];
    }
    g.max_depth = header[3];
    g.bands = header[4];
    g.scheme = header[5];
    g.stored_twists = header[6] != 0;
    g.nodes = nodes.data();
    g.leaf_corners = corners.data();
    g.values = values.data();
    g.gradients = gradients.data();
    g.twists = twists.data();
    const std::size_t B = static_cast<std::size_t>(g.bands) * static_cast<std::size_t>(g.bands);
    const std::size_t n = material.size();
    if (geometry.size() != 9 * n) fail("geometry must hold 9 values per pixel");
    if (materials.size() % (6 + 2 * B) != 0) fail("materials rows must hold 6 + 2 B values");
    const shh::grid::PixelsView<T> pixels{geometry.data(), material.data()};
    const shh::grid::MaterialsView<T> table{materials.data(), materials.size() / (6 + 2 * B)};
    std::vector<T> rgb(3 * n), coefficients(3 * L * L * n);
    std::vector<std::int32_t> leaves(n);
    if (!shh::grid::shade<L, T>(g, pixels, n, table, rgb.data(), threads, coefficients.data(), leaves.data())) {
        fail("shade refused the input (L above the grid's bands, or a material out of range)");
    }
    write(files[10], rgb);
    write(files[11], coefficients);
    write(files[12], leaves);
    return 0;
}

}  // namespace

int main(int argc, char** argv) {
    if (argc != 16) fail("usage: grid_lookup_main float|double THREADS HEADER DOMAIN NODES CORNERS VALUES GRADIENTS "
                         "TWISTS MATERIALS GEOMETRY MATERIAL OUT_RGB OUT_COEFFICIENTS OUT_LEAVES");
    const std::string precision = argv[1];
    const unsigned threads = static_cast<unsigned>(std::strtoul(argv[2], nullptr, 10));
    if (precision == "double") return run<double>(threads, argv + 3);
    if (precision == "float") return run<float>(threads, argv + 3);
    fail("precision must be float or double, got " + precision);
}
