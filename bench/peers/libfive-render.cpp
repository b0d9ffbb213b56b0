/*
 * libfive-render.cpp - our driver: times libfive's heightmap renderer on a
 * model in fidget's .vm text form (the same DAG as the shared models' .frep,
 * read here so that any libfive revision can be used: the .frep files use
 * the opcode numbering of one old revision).
 *
 *   libfive-render MODEL.vm N THREADS PERSPECTIVE REPEAT [2d|3d] [OUT.pgm]
 *
 * 3d (the default): an N^3 heightmap of [-1, 1]^3, `libfive::Voxels
 * vox({-1,-1,-1}, {1,1,1}, N / 2.0f)` (N voxels a side: the resolution is
 * per unit length), with the benchmark camera as a remap: a sample s is
 * the model point s / (1 + P s_z), i.e. the tree is
 * t.remap(X / w, Y / w, Z / w) with w = 1 + P Z (P = 0: no remap).
 * 2d: what libfive's own libfive_tree_render_pixels does, a heightmap one
 * voxel deep at z = 0: Voxels({-1,-1,0}, {1,1,0}, N / 2.0f).
 *
 * Timed: the wall clock around one call of
 *     libfive::Heightmap::render(const std::vector<Evaluator*>&, Voxels, abort)
 * (the overload with pre-allocated evaluators: THREADS evaluators built
 * once, before timing, on tree.optimized(), as the Tree overload of
 * render() does on every call). It fills the depth image and the packed
 * normals (derivatives of every visible voxel), like libmpr's shaded mode.
 * One warm-up frame, then REPEAT frames; prints the set-up time and
 * "... R runs, min A ms, median B ms, max C ms" (mpr-render's format).
 *
 * MODEL may also name a .frep file with a .vm beside it (the shared models
 * come in both forms): the .vm is read. So this driver also serves as
 * bench/run's LIBFIVE_RENDER hook (`driver MODEL.frep N THREADS 0.3 R`).
 *
 * OUT.pgm: 2d an 8-bit mask (255 = filled, i.e. depth > -inf), top row
 * first; 3d a 16-bit PGM holding k + 1 for the voxel index k (0 = far
 * side) of the depth, 0 where empty: the encoding of mpr-render --mode
 * depth, so the two compare pixel for pixel (bench/peers/imgcmp).
 */
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include "libfive/eval/evaluator.hpp"
#include "libfive/render/discrete/heightmap.hpp"
#include "libfive/render/discrete/voxels.hpp"
#include "libfive/tree/tree.hpp"

#ifndef LIBFIVE_REV
#define LIBFIVE_REV "unknown"
#endif

using libfive::Tree;
namespace Op = libfive::Opcode;

static bool load_vm(const char *path, Tree &out) {
    std::ifstream in(path);
    if (!in) {
        std::fprintf(stderr, "%s: cannot open\n", path);
        return false;
    }
    std::map<std::string, Tree> ids;
    static const std::map<std::string, Op::Opcode> un = {
        {"neg", Op::OP_NEG}, {"square", Op::OP_SQUARE}, {"sqrt", Op::OP_SQRT}, {"abs", Op::OP_ABS},
        {"sin", Op::OP_SIN}, {"cos", Op::OP_COS}, {"tan", Op::OP_TAN}, {"asin", Op::OP_ASIN},
        {"acos", Op::OP_ACOS}, {"atan", Op::OP_ATAN}, {"exp", Op::OP_EXP}, {"ln", Op::OP_LOG},
    };
    static const std::map<std::string, Op::Opcode> bin = {
        {"add", Op::OP_ADD}, {"sub", Op::OP_SUB}, {"mul", Op::OP_MUL}, {"div", Op::OP_DIV},
        {"min", Op::OP_MIN}, {"max", Op::OP_MAX},
    };
    std::string line, last;
    int lineno = 0;
    while (std::getline(in, line)) {
        lineno++;
        if (line.empty() || line[0] == '#') continue;
        std::istringstream ss(line);
        std::string id, op, a, b;
        ss >> id >> op >> a >> b;
        if (id.empty()) continue;
        auto arg = [&](const std::string &s, Tree &t) {
            auto it = ids.find(s);
            if (it == ids.end()) return false;
            t = it->second;
            return true;
        };
        Tree t = Tree::invalid(), ta = Tree::invalid(), tb = Tree::invalid();
        if (op == "const") t = Tree(std::strtod(a.c_str(), nullptr));
        else if (op == "var-x") t = Tree::X();
        else if (op == "var-y") t = Tree::Y();
        else if (op == "var-z") t = Tree::Z();
        else if (un.count(op) && arg(a, ta)) t = Tree::unary(un.at(op), ta);
        else if (bin.count(op) && arg(a, ta) && arg(b, tb)) t = Tree::binary(bin.at(op), ta, tb);
        else {
            std::fprintf(stderr, "%s:%d:1: cannot read clause '%s'\n", path, lineno, line.c_str());
            return false;
        }
        ids.insert_or_assign(id, t);
        last = id;
    }
    if (last.empty()) {
        std::fprintf(stderr, "%s: no clauses\n", path);
        return false;
    }
    out = ids.at(last);
    return true;
}

static double now_ms() {
    return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now().time_since_epoch())
        .count();
}

int main(int argc, char **argv) {
    if (argc < 6) {
        std::fprintf(stderr, "usage: %s MODEL.vm N THREADS PERSPECTIVE REPEAT [2d|3d] [OUT.pgm]\n", argv[0]);
        return 2;
    }
    int n = std::atoi(argv[2]), threads = std::atoi(argv[3]), repeat = std::atoi(argv[5]);
    double persp = std::atof(argv[4]);
    bool is3d = !(argc > 6 && std::string(argv[6]) == "2d");
    if (n < 1 || threads < 1 || repeat < 1) {
        std::fprintf(stderr, "%s: bad N, THREADS or REPEAT\n", argv[0]);
        return 2;
    }
    std::string model = argv[1];
    if (model.size() > 5 && model.compare(model.size() - 5, 5, ".frep") == 0) {
        std::string vm = model.substr(0, model.size() - 5) + ".vm";
        if (std::ifstream(vm)) model = vm;
    }
    double t0 = now_ms();
    Tree tree = Tree::invalid();
    if (!load_vm(model.c_str(), tree)) return 1;
    if (persp != 0.0) {
        Tree w = 1.0 + persp * Tree::Z();
        tree = tree.remap(Tree::X() / w, Tree::Y() / w, Tree::Z() / w);
    }
    double t1 = now_ms();
    Tree opt = tree.optimized();
    std::vector<libfive::Evaluator *> es;
    for (int i = 0; i < threads; i++) es.push_back(new libfive::Evaluator(opt));
    double t2 = now_ms();
    libfive::Voxels vox = is3d ? libfive::Voxels({-1, -1, -1}, {1, 1, 1}, n / 2.0f)
                               : libfive::Voxels({-1, -1, 0}, {1, 1, 0}, n / 2.0f);
    std::atomic_bool abort(false);
    auto hm = libfive::Heightmap::render(es, vox, abort); /* warm-up */
    std::vector<double> ms;
    for (int r = 0; r < repeat; r++) {
        double a = now_ms();
        hm = libfive::Heightmap::render(es, vox, abort);
        ms.push_back(now_ms() - a);
    }
    std::sort(ms.begin(), ms.end());
    std::printf("libfive %s: load %.1f ms, optimize + %d evaluators %.1f ms (not timed below)\n", LIBFIVE_REV,
                t1 - t0, threads, t2 - t1);
    std::printf("libfive %s %s %dx%d%s: %d runs, min %.3f ms, median %.3f ms, max %.3f ms (%d threads)\n",
                model.c_str(), is3d ? "3d" : "2d", n, n, is3d ? ("x" + std::to_string(n)).c_str() : "", repeat,
                ms[0], ms[ms.size() / 2], ms.back(), threads);
    if (argc > 7) {
        FILE *f = std::fopen(argv[7], "wb");
        if (!f) {
            std::fprintf(stderr, "%s: cannot write %s\n", argv[0], argv[7]);
            return 1;
        }
        int rows = (int)hm->depth.rows(), cols = (int)hm->depth.cols();
        std::fprintf(f, "P5\n%d %d\n%d\n", cols, rows, is3d ? 65535 : 255);
        const float zlo = vox.lower.z(), zhi = vox.upper.z();
        int nz = (int)vox.pts[2].size();
        for (int r = 0; r < rows; r++) {
            int j = rows - 1 - r; /* depth(j, i): j counts from y = -1 */
            for (int i = 0; i < cols; i++) {
                float z = hm->depth(j, i);
                if (!is3d) {
                    std::fputc(std::isinf(z) ? 0 : 255, f);
                    continue;
                }
                unsigned v = 0;
                if (!std::isinf(z)) {
                    long k = std::lround((z - zlo) / (zhi - zlo) * nz - 0.5);
                    v = (unsigned)std::clamp(k + 1, 1L, 65535L);
                }
                std::fputc((int)(v >> 8), f);
                std::fputc((int)(v & 255), f);
            }
        }
        std::fclose(f);
    }
    for (auto e : es) delete e;
    return 0;
}
