/*
 * mesh-libfive.cpp - our driver for libfive's mesher, for bench/mesh-run.
 * Built only where a libfive build exists (bench/mesh-run says how); never
 * part of the distribution's build.
 *
 *   mesh-libfive MODEL.vm N THREADS REPEAT MAX_ERR [OUT.stl]
 *
 * Reads a model in the .vm text form into a libfive::Tree (any libfive
 * revision; the shared .frep files use one old revision's opcodes) and
 * times libfive::Mesh::render(evaluators, Region [-1, 1]^3, settings),
 * the call libfive_tree_save_mesh makes, with settings.workers = THREADS
 * evaluators built once before timing, settings.min_feature = 3 / N (its
 * octree subdivides [-1, 1] until a cell edge is below min_feature: N
 * cells a side for N a power of two) and settings.max_err = MAX_ERR
 * (libfive's own default is 1e-8; -1 disables its cell merging). One
 * warm-up run, then REPEAT; prints "... R runs, min A ms, median B ms,
 * max C ms" and the triangle and vertex counts (libfive's vertex 0 is a
 * placeholder and not counted), and writes the last mesh to OUT.stl.
 */
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include "libfive/eval/evaluator.hpp"
#include "libfive/render/brep/mesh.hpp"
#include "libfive/render/brep/region.hpp"
#include "libfive/render/brep/settings.hpp"
#include "libfive/tree/tree.hpp"

#ifndef LIBFIVE_REV
#define LIBFIVE_REV "unknown"
#endif

using libfive::Tree;
namespace Op = libfive::Opcode;

/* One clause a line: "_id op args..."; the last line is the output. */
static bool read_vm(const char *path, Tree &out) {
    std::ifstream in(path);
    if (!in) {
        std::fprintf(stderr, "%s: cannot open\n", path);
        return false;
    }
    static const std::map<std::string, Op::Opcode> unary = {
        {"neg", Op::OP_NEG},   {"square", Op::OP_SQUARE}, {"sqrt", Op::OP_SQRT}, {"abs", Op::OP_ABS},
        {"sin", Op::OP_SIN},   {"cos", Op::OP_COS},       {"tan", Op::OP_TAN},   {"asin", Op::OP_ASIN},
        {"acos", Op::OP_ACOS}, {"atan", Op::OP_ATAN},     {"exp", Op::OP_EXP},   {"ln", Op::OP_LOG}};
    static const std::map<std::string, Op::Opcode> binary = {
        {"add", Op::OP_ADD}, {"sub", Op::OP_SUB}, {"mul", Op::OP_MUL},
        {"div", Op::OP_DIV}, {"min", Op::OP_MIN}, {"max", Op::OP_MAX}};
    std::map<std::string, Tree> env;
    std::string line, last;
    for (int no = 1; std::getline(in, line); no++) {
        if (line.empty() || line[0] == '#') continue;
        std::istringstream words(line);
        std::string id, op, a, b;
        words >> id >> op >> a >> b;
        if (id.empty()) continue;
        auto get = [&](const std::string &k) -> const Tree * {
            auto it = env.find(k);
            return it == env.end() ? nullptr : &it->second;
        };
        Tree t = Tree::invalid();
        if (op == "const") t = Tree(std::strtod(a.c_str(), nullptr));
        else if (op == "var-x") t = Tree::X();
        else if (op == "var-y") t = Tree::Y();
        else if (op == "var-z") t = Tree::Z();
        else if (unary.count(op) && get(a)) t = Tree::unary(unary.at(op), *get(a));
        else if (binary.count(op) && get(a) && get(b)) t = Tree::binary(binary.at(op), *get(a), *get(b));
        else {
            std::fprintf(stderr, "%s:%d:1: unknown clause\n", path, no);
            return false;
        }
        env.insert_or_assign(id, t);
        last = id;
    }
    if (last.empty()) return false;
    out = env.at(last);
    return true;
}

static double now_ms() {
    using namespace std::chrono;
    return duration<double, std::milli>(steady_clock::now().time_since_epoch()).count();
}

int main(int argc, char **argv) {
    if (argc < 6) {
        std::fprintf(stderr, "usage: %s MODEL.vm N THREADS REPEAT MAX_ERR [OUT.stl]\n", argv[0]);
        return 2;
    }
    int n = std::atoi(argv[2]), threads = std::atoi(argv[3]), repeat = std::atoi(argv[4]);
    double max_err = std::atof(argv[5]);
    if (n < 1 || threads < 1 || repeat < 1) return 2;
    Tree tree = Tree::invalid();
    if (!read_vm(argv[1], tree)) return 1;
    Tree opt = tree.optimized();
    std::vector<libfive::Evaluator> es;
    es.reserve(threads);
    for (int i = 0; i < threads; i++) es.emplace_back(opt);
    libfive::Region<3> region({-1, -1, -1}, {1, 1, 1});
    libfive::BRepSettings settings;
    settings.min_feature = 3.0 / n;
    settings.max_err = max_err;
    settings.workers = (unsigned)threads;
    auto mesh = libfive::Mesh::render(es.data(), region, settings);      /* warm-up */
    std::vector<double> ms;
    for (int r = 0; r < repeat; r++) {
        double t0 = now_ms();
        mesh = libfive::Mesh::render(es.data(), region, settings);
        ms.push_back(now_ms() - t0);
    }
    std::sort(ms.begin(), ms.end());
    std::printf("libfive %s %s %d max_err %g: %d runs, min %.1f ms, median %.1f ms, max %.1f ms (%d threads)\n",
                LIBFIVE_REV, argv[1], n, max_err, repeat, ms[0], ms[ms.size() / 2], ms.back(), threads);
    std::printf("mesh: %zu triangles, %zu vertices\n", mesh ? mesh->branes.size() : 0,
                mesh && !mesh->verts.empty() ? mesh->verts.size() - 1 : 0);
    if (argc > 6 && mesh && !mesh->saveSTL(argv[6])) {
        std::fprintf(stderr, "%s: cannot write %s\n", argv[0], argv[6]);
        return 1;
    }
    return 0;
}
