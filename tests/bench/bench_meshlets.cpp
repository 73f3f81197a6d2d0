// bench_meshlets: sokudo's meshlet builder (tools/meshlet_builder.h, parallel spatial chunks)
// against meshopt_buildMeshlets on the whole mesh (same limits, cone_weight 0.25), both followed
// by per-meshlet bounds. Prints one table: build time, throughput, meshlets, triangles and
// vertices per meshlet, mean sphere radius, fraction of meshlets cone-culled over 64 random
// orthographic view directions (dot(view, axis) >= cutoff), and sokudo / meshopt ratios; also the
// mean radius and cone-culled fraction of sokudo's meshlets with meshopt_computeMeshletBounds'
// bounds (not timed), which separate the clustering's share of the ratios from the bounds'.
//
// --threads N runs everything on N worker threads: with 1, both builders on one core (the
// per-core figure); with more, a third row runs meshopt on N spatial chunks in parallel (the
// obvious way a user parallelises it) and sokudo is compared with that row too.
//
//   bench_meshlets [--reps N] [--threads N] [--torus TRIANGLES]... [--max-vertices V] [--max-triangles T] FILE...
//   bench_meshlets --write-torus TRIANGLES OUT.ply     (writes the generated surface, binary PLY)
#include <meshoptimizer.h>
#include <tbb/global_control.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <random>
#include <thread>
#include <string>
#include <vector>

#include "formats/io/mesh_reader.h"
#include "tools/mesh_converter.h"
#include "tools/meshlet_builder.h"

using namespace sokudo;

namespace {

// A bumpy torus tessellated as a u x v grid: 2 * nu * nv triangles, rows in file order.
MeshInput make_torus(uint64_t triangles) {
  const uint32_t nv = std::max<uint32_t>(3, uint32_t(std::sqrt(double(triangles) / 4.0)));
  const uint32_t nu = 2 * nv;
  MeshInput m;
  m.positions.reserve(size_t(nu) * nv * 3);
  for (uint32_t i = 0; i < nu; ++i) {
    const double u = 2 * M_PI * i / nu;
    for (uint32_t j = 0; j < nv; ++j) {
      const double v = 2 * M_PI * j / nv;
      const double r = 0.35 * (1 + 0.08 * std::sin(9 * u) * std::sin(7 * v));
      m.positions.push_back(float((1 + r * std::cos(v)) * std::cos(u)));
      m.positions.push_back(float((1 + r * std::cos(v)) * std::sin(u)));
      m.positions.push_back(float(r * std::sin(v)));
    }
  }
  m.triangles.reserve(size_t(nu) * nv * 6);
  for (uint32_t i = 0; i < nu; ++i)
    for (uint32_t j = 0; j < nv; ++j) {
      const uint32_t a = i * nv + j, b = ((i + 1) % nu) * nv + j, c = ((i + 1) % nu) * nv + (j + 1) % nv,
                     d = i * nv + (j + 1) % nv;
      m.triangles.insert(m.triangles.end(), {a, b, c, a, c, d});
    }
  m.parts.push_back({"torus", 0, m.triangles.size() / 3});
  m.format = "generated";
  return m;
}

int write_torus(uint64_t triangles, const char* path) {
  MeshInput m = make_torus(triangles);
  FILE* f = std::fopen(path, "wb");
  if (!f) {
    std::perror(path);
    return 1;
  }
  std::fprintf(
      f,
      "ply\nformat binary_little_endian 1.0\nelement vertex %zu\nproperty float x\nproperty float y\nproperty float z\n"
      "element face %zu\nproperty list uchar int vertex_indices\nend_header\n",
      m.positions.size() / 3, m.triangles.size() / 3);
  std::fwrite(m.positions.data(), 4, m.positions.size(), f);
  std::vector<unsigned char> buf;
  for (size_t t = 0; t < m.triangles.size() / 3; ++t) {
    buf.push_back(3);
    const auto* p = reinterpret_cast<const unsigned char*>(&m.triangles[t * 3]);
    buf.insert(buf.end(), p, p + 12);
    if (buf.size() > (1 << 20)) {
      std::fwrite(buf.data(), 1, buf.size(), f);
      buf.clear();
    }
  }
  std::fwrite(buf.data(), 1, buf.size(), f);
  std::fclose(f);
  std::printf("wrote %s: %zu vertices, %zu triangles\n", path, m.positions.size() / 3, m.triangles.size() / 3);
  return 0;
}

struct Stats {
  double seconds = 1e30;
  size_t meshlets = 0;
  double avg_tris = 0, avg_verts = 0, mean_radius = 0, culled = 0;
  // sokudo only: the same meshlets' mean radius with meshopt_computeMeshletBounds' spheres, to
  // tell the clustering's share of the radius from the sphere fit's (not timed).
  double meshopt_sphere_radius = 0, meshopt_cone_culled = 0;
};

struct Cone {
  float axis[3], cutoff;
};

void finish_stats(Stats& s, const std::vector<Cone>& cones, const std::vector<float>& radii, uint64_t tris,
                  uint64_t verts, const std::vector<std::array<float, 3>>& dirs) {
  s.meshlets = radii.size();
  s.avg_tris = double(tris) / double(s.meshlets);
  s.avg_verts = double(verts) / double(s.meshlets);
  double rs = 0;
  for (float r : radii) rs += r;
  s.mean_radius = rs / double(s.meshlets);
  uint64_t culled = 0;
  for (const auto& c : cones)
    for (const auto& d : dirs) culled += d[0] * c.axis[0] + d[1] * c.axis[1] + d[2] * c.axis[2] >= c.cutoff;
  s.culled = double(culled) / double(cones.size() * dirs.size());
}

Stats run_meshopt(const MeshInput& m, const MeshletOptions& o, int reps,
                  const std::vector<std::array<float, 3>>& dirs) {
  Stats s;
  const size_t nv = m.positions.size() / 3;
  std::vector<Cone> cones;
  std::vector<float> radii;
  uint64_t tris = 0, verts = 0;
  for (int r = 0; r < reps; ++r) {
    const auto t0 = std::chrono::steady_clock::now();
    const size_t bound = meshopt_buildMeshletsBound(m.triangles.size(), o.max_vertices, o.max_triangles);
    std::vector<meshopt_Meshlet> ml(bound);
    std::vector<unsigned int> mv(bound * o.max_vertices);
    std::vector<unsigned char> mt(bound * o.max_triangles * 3);
    const size_t count =
        meshopt_buildMeshlets(ml.data(), mv.data(), mt.data(), m.triangles.data(), m.triangles.size(),
                              m.positions.data(), nv, 12, o.max_vertices, o.max_triangles, o.cone_weight);
    cones.resize(count);
    radii.resize(count);
    for (size_t i = 0; i < count; ++i) {
      const auto b = meshopt_computeMeshletBounds(&mv[ml[i].vertex_offset], &mt[ml[i].triangle_offset],
                                                  ml[i].triangle_count, m.positions.data(), nv, 12);
      radii[i] = b.radius;
      std::memcpy(cones[i].axis, b.cone_axis, 12);
      cones[i].cutoff = b.cone_cutoff;
    }
    s.seconds = std::min(s.seconds, std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
    tris = verts = 0;
    for (size_t i = 0; i < count; ++i) {
      tris += ml[i].triangle_count;
      verts += ml[i].vertex_count;
    }
  }
  finish_stats(s, cones, radii, tris, verts, dirs);
  return s;
}

// meshopt parallelised the obvious way a user would: the triangles split into `parts` spatial
// chunks (sorted by centroid along the longest axis of the bounding box, cut into equal runs),
// meshopt_buildMeshlets on each chunk on the worker pool, then the bounds. Timed like run_meshopt.
Stats run_meshopt_chunks(const MeshInput& m, const MeshletOptions& o, int reps,
                         const std::vector<std::array<float, 3>>& dirs, size_t parts) {
  Stats s;
  const size_t nv = m.positions.size() / 3, nt = m.triangles.size() / 3;
  std::vector<Cone> cones;
  std::vector<float> radii;
  uint64_t tris = 0, verts = 0;
  for (int r = 0; r < reps; ++r) {
    const auto t0 = std::chrono::steady_clock::now();
    float lo[3] = {1e30f, 1e30f, 1e30f}, hi[3] = {-1e30f, -1e30f, -1e30f};
    for (size_t v = 0; v < nv; ++v)
      for (int a = 0; a < 3; ++a)
        lo[a] = std::min(lo[a], m.positions[v * 3 + a]), hi[a] = std::max(hi[a], m.positions[v * 3 + a]);
    int axis = 0;
    for (int a = 1; a < 3; ++a) axis = hi[a] - lo[a] > hi[axis] - lo[axis] ? a : axis;
    std::vector<std::pair<float, uint32_t>> key(nt);
    for (size_t t = 0; t < nt; ++t) {
      float c = 0;
      for (int k = 0; k < 3; ++k) c += m.positions[size_t(m.triangles[t * 3 + k]) * 3 + axis];
      key[t] = {c, uint32_t(t)};
    }
    std::sort(key.begin(), key.end());
    struct Part {
      std::vector<unsigned int> indices, mv;
      std::vector<unsigned char> mt;
      std::vector<meshopt_Meshlet> ml;
    };
    std::vector<Part> out(parts);
    tbb::parallel_for(size_t(0), parts, [&](size_t p) {
      const size_t t0p = nt * p / parts, t1p = nt * (p + 1) / parts;
      Part& P = out[p];
      for (size_t i = t0p; i < t1p; ++i)
        for (int k = 0; k < 3; ++k) P.indices.push_back(m.triangles[size_t(key[i].second) * 3 + k]);
      const size_t bound = meshopt_buildMeshletsBound(P.indices.size(), o.max_vertices, o.max_triangles);
      P.ml.resize(bound);
      P.mv.resize(bound * o.max_vertices);
      P.mt.resize(bound * o.max_triangles * 3);
      P.ml.resize(meshopt_buildMeshlets(P.ml.data(), P.mv.data(), P.mt.data(), P.indices.data(), P.indices.size(),
                                        m.positions.data(), nv, 12, o.max_vertices, o.max_triangles, o.cone_weight));
    });
    std::vector<size_t> first(parts + 1, 0);
    for (size_t p = 0; p < parts; ++p) first[p + 1] = first[p] + out[p].ml.size();
    cones.resize(first.back());
    radii.resize(first.back());
    tbb::parallel_for(size_t(0), parts, [&](size_t p) {
      for (size_t i = 0; i < out[p].ml.size(); ++i) {
        const auto& ml = out[p].ml[i];
        const auto b = meshopt_computeMeshletBounds(&out[p].mv[ml.vertex_offset], &out[p].mt[ml.triangle_offset],
                                                    ml.triangle_count, m.positions.data(), nv, 12);
        radii[first[p] + i] = b.radius;
        std::memcpy(cones[first[p] + i].axis, b.cone_axis, 12);
        cones[first[p] + i].cutoff = b.cone_cutoff;
      }
    });
    s.seconds = std::min(s.seconds, std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
    tris = verts = 0;
    for (const auto& P : out)
      for (const auto& ml : P.ml) tris += ml.triangle_count, verts += ml.vertex_count;
  }
  finish_stats(s, cones, radii, tris, verts, dirs);
  return s;
}

Stats run_sokudo(const MeshInput& m, const MeshletOptions& o, int reps, const std::vector<std::array<float, 3>>& dirs) {
  Stats s;
  const size_t nv = m.positions.size() / 3;
  std::vector<Cone> cones;
  std::vector<float> radii;
  uint64_t tris = 0, verts = 0;
  for (int r = 0; r < reps; ++r) {
    const auto t0 = std::chrono::steady_clock::now();
    auto chunks = build_meshlets(m.positions.data(), nv, m.triangles, o);
    std::vector<size_t> first(chunks.size() + 1, 0);
    for (size_t c = 0; c < chunks.size(); ++c) first[c + 1] = first[c] + chunks[c].meshlets.size();
    cones.resize(first.back());
    radii.resize(first.back());
    tbb::parallel_for(size_t(0), chunks.size(), [&](size_t c) {
      std::vector<float> local;
      for (size_t i = 0; i < chunks[c].meshlets.size(); ++i) {
        const auto& ml = chunks[c].meshlets[i];
        local.resize(size_t(ml.vertex_count) * 3);
        for (uint32_t v = 0; v < ml.vertex_count; ++v)
          std::memcpy(&local[v * 3], &m.positions[size_t(chunks[c].vertices[ml.vertex_offset + v]) * 3], 12);
        const auto b = compute_meshlet_bounds(local.data(), ml.vertex_count,
                                              &chunks[c].triangles[size_t(ml.triangle_offset) * 3], ml.triangle_count);
        radii[first[c] + i] = b.radius;
        std::memcpy(cones[first[c] + i].axis, b.cone_axis, 12);
        cones[first[c] + i].cutoff = b.cone_cutoff;
      }
    });
    s.seconds = std::min(s.seconds, std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
    if (r == reps - 1) {
      double sum = 0;
      size_t count = 0;
      uint64_t culled = 0;
      for (const auto& c : chunks)
        for (const auto& ml : c.meshlets) {
          const auto mb =
              meshopt_computeMeshletBounds(&c.vertices[ml.vertex_offset], &c.triangles[size_t(ml.triangle_offset) * 3],
                                           ml.triangle_count, m.positions.data(), nv, 12);
          sum += mb.radius;
          for (const auto& d : dirs)
            culled += d[0] * mb.cone_axis[0] + d[1] * mb.cone_axis[1] + d[2] * mb.cone_axis[2] >= mb.cone_cutoff;
          ++count;
        }
      s.meshopt_sphere_radius = count ? sum / double(count) : 0;
      s.meshopt_cone_culled = count ? double(culled) / double(count * dirs.size()) : 0;
    }
    tris = verts = 0;
    for (const auto& c : chunks)
      for (const auto& ml : c.meshlets) {
        tris += ml.triangle_count;
        verts += ml.vertex_count;
      }
  }
  finish_stats(s, cones, radii, tris, verts, dirs);
  return s;
}

}  // namespace

int main(int argc, char** argv) {
  int reps = 3;
  int threads = int(std::thread::hardware_concurrency());
  bool only_sokudo = false;  // profiling aid
  bool markdown = false;
  MeshletOptions o;
  o.cone_weight = 0.25f;
  std::vector<std::string> files;
  std::vector<uint64_t> tori;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--write-torus" && i + 2 < argc) return write_torus(std::stoull(argv[i + 1]), argv[i + 2]);
    if (a == "--reps" && i + 1 < argc)
      reps = std::stoi(argv[++i]);
    else if (a == "--threads" && i + 1 < argc)
      threads = std::max(1, std::stoi(argv[++i]));
    else if (a == "--torus" && i + 1 < argc)
      tori.push_back(std::stoull(argv[++i]));
    else if (a == "--max-vertices" && i + 1 < argc)
      o.max_vertices = uint32_t(std::stoul(argv[++i]));
    else if (a == "--max-triangles" && i + 1 < argc)
      o.max_triangles = uint32_t(std::stoul(argv[++i]));
    else if (a == "--only-sokudo")
      only_sokudo = true;
    else if (a == "--markdown")
      markdown = true;
    else if (a == "--chunk" && i + 1 < argc)
      o.chunk_triangles = uint32_t(std::stoul(argv[++i]));
    else
      files.push_back(a);
  }
  tbb::global_control limit(tbb::global_control::max_allowed_parallelism, size_t(threads));
  std::mt19937 rng(12345);
  std::normal_distribution<float> g;
  std::vector<std::array<float, 3>> dirs(64);
  for (auto& d : dirs) {
    float l = 0;
    do {
      d = {g(rng), g(rng), g(rng)};
      l = std::sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
    } while (l < 1e-3f);
    for (float& x : d) x /= l;
  }
  std::printf(
      "limits %u vertices / %u triangles, cone_weight %.2f, best of %d runs, %d worker thread%s (%u hardware)%s\n",
      o.max_vertices, o.max_triangles, o.cone_weight, reps, threads, threads == 1 ? "" : "s",
      std::thread::hardware_concurrency(), markdown ? "\n" : "");
  const char* row = markdown ? "| %s | %llu | %s | %.1f | %.2f | %zu | %.1f | %.1f | %.6g | %.1f%% |\n"
                             : "%-26s %10llu %-8s %9.1f %8.2f %9zu %7.1f %7.1f %12.6g %6.1f%%\n";
  if (markdown) {
    std::printf(
        "| mesh | triangles | builder | time ms | Mtri/s | meshlets | tri/meshlet | vtx/meshlet | mean radius | "
        "cone-culled |\n");
    std::printf("|---|---:|---|---:|---:|---:|---:|---:|---:|---:|\n");
  } else {
    std::printf("%-26s %10s %-8s %9s %8s %9s %7s %7s %12s %7s\n", "mesh", "triangles", "builder", "time ms", "Mtri/s",
                "meshlets", "tri/ml", "vtx/ml", "mean radius", "culled");
  }
  struct Item {
    std::string name;
    MeshInput mesh;
  };
  std::vector<Item> items;
  for (const auto& f : files) {
    MeshInput m;
    std::string base = f.substr(f.find_last_of('/') + 1);
    Status st = read_mesh_file(f, base, m);
    if (!st.is_ok()) {
      std::fprintf(stderr, "%s\n", st.to_string().c_str());
      return 2;
    }
    MeshConvertSummary sum;
    st = prepare_mesh(m, 0, NormalOptions{180, false}, sum);
    if (!st.is_ok()) {
      std::fprintf(stderr, "%s\n", st.to_string().c_str());
      return 2;
    }
    items.push_back({base, std::move(m)});
  }
  for (uint64_t t : tori) {
    MeshInput m = make_torus(t);
    items.push_back({"torus_" + std::to_string(m.triangles.size() / 3), std::move(m)});
  }
  double worst_speed = 1e30, worst_chunked = 1e30, worst_radius = 0, worst_tris = 1e30;
  for (const auto& it : items) {
    const uint64_t nt = it.mesh.triangles.size() / 3;
    const Stats a = only_sokudo ? Stats{} : run_meshopt(it.mesh, o, reps, dirs);
    const Stats b = run_sokudo(it.mesh, o, reps, dirs);
    const Stats c = threads > 1 && !only_sokudo ? run_meshopt_chunks(it.mesh, o, reps, dirs, size_t(threads)) : Stats{};
    const std::string chunked = "meshopt x" + std::to_string(threads) + " chunks";
    for (const auto& [label, s] :
         {std::pair<const char*, const Stats&>{"meshopt", a}, {chunked.c_str(), c}, {"sokudo", b}}) {
      if (&s == &c && threads == 1) continue;
      std::printf(row, it.name.substr(0, 26).c_str(), (unsigned long long)nt, label, s.seconds * 1e3,
                  double(nt) / s.seconds / 1e6, s.meshlets, s.avg_tris, s.avg_verts, s.mean_radius, s.culled * 100);
    }
    const double speed = a.seconds / b.seconds, radius = b.mean_radius / a.mean_radius, tris = b.avg_tris / a.avg_tris;
    std::printf(markdown ? "| %s | %s | %s | %.2fx throughput | %s | %s | %.3fx | %s | %.3fx | %.2fx |\n"
                         : "%-26s %10s %-8s %8.2fx %8s %9s %6.3fx %7s %11.3fx %6.2fx\n",
                "", "", "sokudo/meshopt", speed, "", "", tris, "", radius, a.culled > 0 ? b.culled / a.culled : 0.0);
    if (threads > 1 && !only_sokudo) {
      std::printf(markdown ? "| %s | %s | %s | %.2fx throughput | %s | %s | %.3fx | %s | %.3fx | %.2fx |\n"
                           : "%-26s %10s %-8s %8.2fx %8s %9s %6.3fx %7s %11.3fx %6.2fx\n",
                  "", "", ("sokudo/" + chunked).c_str(), c.seconds / b.seconds, "", "", b.avg_tris / c.avg_tris, "",
                  b.mean_radius / c.mean_radius, c.culled > 0 ? b.culled / c.culled : 0.0);
    }
    if (!only_sokudo) {
      std::printf(markdown ? "| | | sokudo meshlets, meshopt bounds | | | | | | %.6g (%.3fx) | %.1f%% |\n"
                           : "                                      sokudo meshlets, meshopt bounds: mean radius %.6g "
                             "(%.3fx), cone-culled %.1f%%\n",
                  b.meshopt_sphere_radius, b.meshopt_sphere_radius / a.mean_radius, b.meshopt_cone_culled * 100);
    }
    if (nt >= 100000) {
      worst_speed = std::min(worst_speed, speed);
      if (threads > 1 && !only_sokudo) worst_chunked = std::min(worst_chunked, c.seconds / b.seconds);
      worst_radius = std::max(worst_radius, radius);
      worst_tris = std::min(worst_tris, tris);
    }
  }
  if (worst_speed < 1e29) {
    auto met = [](bool ok) { return ok ? "met" : "**not met**"; };
    std::printf(
        "%smeshes >= 100k triangles: throughput >= %.2fx meshopt (target 2x: %s), mean radius <= %.3fx (target <= "
        "1.0x: %s), triangles per meshlet >= %.3fx (target >= 0.98x: %s)",
        markdown ? "\n" : "", worst_speed, met(worst_speed >= 2), worst_radius, met(worst_radius <= 1), worst_tris,
        met(worst_tris >= 0.98));
    if (worst_chunked < 1e29)
      std::printf("; against meshopt on %d chunks: throughput >= %.2fx (target 2x: %s)", threads, worst_chunked,
                  met(worst_chunked >= 2));
    std::printf("\n");
  }
  return 0;
}
