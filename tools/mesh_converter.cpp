#include "tools/mesh_converter.h"

#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstring>

#include "formats/archive/brick_codec.h"
#include "formats/archive/checksum.h"
#include "formats/archive/file_name.h"
#include "tools/crease_normals.h"
#include "tools/vertex_welder.h"

namespace sokudo {

namespace {

using Clock = std::chrono::steady_clock;
double since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

}  // namespace

bool zero_area(const float* a, const float* b, const float* c) {
  const double e1[3] = {double(b[0]) - a[0], double(b[1]) - a[1], double(b[2]) - a[2]};
  const double e2[3] = {double(c[0]) - a[0], double(c[1]) - a[1], double(c[2]) - a[2]};
  const double n0 = e1[1] * e2[2] - e1[2] * e2[1], n1 = e1[2] * e2[0] - e1[0] * e2[2],
               n2 = e1[0] * e2[1] - e1[1] * e2[0];
  return n0 == 0 && n1 == 0 && n2 == 0;
}

namespace {

// One planned page: a run of meshlets of one part.
struct PagePlan {
  uint32_t part;
  size_t first, count;  // into the part's flattened meshlet list
};

struct MeshletRef {
  uint32_t chunk, meshlet;
};

struct AssembledPage {
  sok::MeshPageRecord record{};
  std::vector<sok::MeshletRecord> meshlets;
  std::vector<unsigned char> payload;
  double max_error = 0;
  double lo[3], hi[3];
};

struct PageWorker {
  BrickEncoder encoder;
  std::vector<unsigned char> raw;
  std::vector<float> decoded, local;
  PageWorker(sok::Codec c, int level) : encoder(c, level) {}
};

}  // namespace

// What a MeshObjectWriter carries from part to part: the per-thread page workers, the tables in
// archive order, the part being written and the totals the summary derives from them.
struct MeshRun {
  MeshRun(const MeshConvertOptions& opt, uint64_t units_before, uint64_t units)
      : o(opt),
        total_units(units),
        units_done(units_before),
        workers([&opt] { return PageWorker(opt.codec, opt.zstd_level); }) {}
  const MeshConvertOptions& o;
  const uint64_t total_units;  // progress: triangles clustered + triangles written
  std::atomic<uint64_t> units_done;
  tbb::enumerable_thread_specific<PageWorker> workers;
  std::vector<uint32_t> part_mark;  // per vertex: the mark of the last call that counted it
  uint32_t mark = 0;
  std::vector<sok::MeshPartRecord> parts;
  std::vector<sok::MeshPageRecord> pages;
  std::vector<sok::MeshletRecord> meshlets;
  sok::MeshPartRecord part{};  // the part being written
  double part_lo[3], part_hi[3];
  double radius_sum = 0, max_error = 0;
  double lo[3] = {INFINITY, INFINITY, INFINITY}, hi[3] = {-INFINITY, -INFINITY, -INFINITY};
};

namespace {

// Copies the source positions of the page's V vertices into w.local, in page order, widening
// lo/hi to their box (the Q16 grid spans it).
void gather_positions(const MeshInput& mesh, const std::vector<MeshletChunk>& chunks,
                      const std::vector<MeshletRef>& refs, const PagePlan& plan, uint32_t V, PageWorker& w,
                      float (&lo)[3], float (&hi)[3]) {
  w.local.resize(size_t(V) * 3);
  size_t k = 0;
  for (size_t i = plan.first; i < plan.first + plan.count; ++i) {
    const auto& c = chunks[refs[i].chunk];
    const auto& m = c.meshlets[refs[i].meshlet];
    for (uint32_t j = 0; j < m.vertex_count; ++j, ++k) {
      const float* p = &mesh.positions[size_t(c.vertices[m.vertex_offset + j]) * 3];
      for (int a = 0; a < 3; ++a) {
        w.local[k * 3 + a] = p[a];
        lo[a] = std::min(lo[a], p[a]);
        hi[a] = std::max(hi[a], p[a]);
      }
    }
  }
}

// Writes the page's positions (w.local, box lo/hi) into w.raw in the page's format and keeps the
// values a reader decodes in w.decoded: the bounds and meshlet spheres are computed from those, so
// they hold for what the player draws. Sets the record's Q16 scale and out.max_error.
void encode_positions(const MeshConvertOptions& o, uint32_t V, const float (&lo)[3], const float (&hi)[3],
                      PageWorker& w, AssembledPage& out) {
  auto& rec = out.record;
  w.decoded.resize(size_t(V) * 3);
  out.max_error = 0;
  if (o.positions == sok::PositionFormat::kQ16) {
    float scale[3];
    for (int a = 0; a < 3; ++a) {
      scale[a] = (hi[a] - lo[a]) / 65535.f;
      if (!(scale[a] > 0) || !std::isfinite(scale[a])) scale[a] = 0;
      rec.q_scale[a] = scale[a];
    }
    for (uint32_t v = 0; v < V; ++v) {
      uint16_t q[4] = {0, 0, 0, 0};
      for (int a = 0; a < 3; ++a) {
        const float p = w.local[size_t(v) * 3 + a];
        long qi = scale[a] > 0 ? std::lround((double(p) - lo[a]) / scale[a]) : 0;
        qi = std::clamp(qi, 0L, 65535L);
        // The rounding of the float decode may favour a neighbouring step: take the closer.
        float best = lo[a] + float(qi) * scale[a];
        for (long d : {qi - 1, qi + 1}) {
          if (d < 0 || d > 65535) continue;
          const float alt = lo[a] + float(d) * scale[a];
          if (std::fabs(double(alt) - p) < std::fabs(double(best) - p)) {
            best = alt;
            qi = d;
          }
        }
        q[a] = uint16_t(qi);
        w.decoded[size_t(v) * 3 + a] = best;
        out.max_error = std::max(out.max_error, std::fabs(double(best) - p));
      }
      std::memcpy(w.raw.data() + size_t(v) * 8, q, 8);
    }
  } else {
    std::memcpy(w.decoded.data(), w.local.data(), w.local.size() * sizeof(float));
    std::memcpy(w.raw.data(), w.local.data(), w.local.size() * sizeof(float));
  }
}

// The page's box from its decoded positions, into out.lo/hi and the record. For Q16 the record's
// minimum stays the grid origin lo, which decoding adds the steps to.
void decoded_box(const MeshConvertOptions& o, uint32_t V, const float (&lo)[3], const PageWorker& w,
                 AssembledPage& out) {
  auto& rec = out.record;
  for (int a = 0; a < 3; ++a) {
    out.lo[a] = INFINITY;
    out.hi[a] = -INFINITY;
  }
  for (uint32_t v = 0; v < V; ++v)
    for (int a = 0; a < 3; ++a) {
      out.lo[a] = std::min(out.lo[a], double(w.decoded[size_t(v) * 3 + a]));
      out.hi[a] = std::max(out.hi[a], double(w.decoded[size_t(v) * 3 + a]));
    }
  for (int a = 0; a < 3; ++a) {
    rec.box_min[a] = o.positions == sok::PositionFormat::kQ16 ? lo[a] : float(out.lo[a]);
    rec.box_max[a] = float(out.hi[a]);
  }
}

// Writes the page's normals and indices into w.raw (layout lay) and fills out.meshlets, each
// meshlet's bounds computed from the decoded positions.
void write_meshlets(const MeshInput& mesh, const std::vector<MeshletChunk>& chunks, const std::vector<MeshletRef>& refs,
                    const PagePlan& plan, const MeshConvertOptions& o, const PageLayout& lay, PageWorker& w,
                    AssembledPage& out) {
  unsigned char* nrm = w.raw.data() + lay.normals_offset;
  unsigned char* idx = w.raw.data() + lay.indices_offset;
  out.meshlets.clear();
  uint32_t vo = 0, to = 0;
  for (size_t i = plan.first; i < plan.first + plan.count; ++i) {
    const auto& c = chunks[refs[i].chunk];
    const auto& m = c.meshlets[refs[i].meshlet];
    for (uint32_t j = 0; j < m.vertex_count; ++j) {
      const float* n = &mesh.normals[size_t(c.vertices[m.vertex_offset + j]) * 3];
      if (o.normals == sok::NormalFormat::kOct16) {
        int16_t e[2];
        encode_oct16(n, e);
        std::memcpy(nrm + size_t(vo + j) * 4, e, 4);
      } else {
        std::memcpy(nrm + size_t(vo + j) * 12, n, 12);
      }
    }
    std::memcpy(idx + size_t(to) * 3, &c.triangles[size_t(m.triangle_offset) * 3], size_t(m.triangle_count) * 3);
    const MeshletBounds b = compute_meshlet_bounds(&w.decoded[size_t(vo) * 3], m.vertex_count,
                                                   &c.triangles[size_t(m.triangle_offset) * 3], m.triangle_count);
    sok::MeshletRecord r{};
    std::memcpy(r.center, b.center, sizeof r.center);
    r.radius = b.radius;
    std::memcpy(r.cone_apex, b.cone_apex, sizeof r.cone_apex);
    r.cone_cutoff = b.cone_cutoff;
    std::memcpy(r.cone_axis, b.cone_axis, sizeof r.cone_axis);
    r.vertex_offset = vo;
    r.triangle_offset = to;
    r.vertex_count = uint16_t(m.vertex_count);
    r.triangle_count = uint16_t(m.triangle_count);
    r.part = plan.part;
    out.meshlets.push_back(r);
    vo += m.vertex_count;
    to += m.triangle_count;
  }
}

// Page sphere around the box centre, containing every meshlet sphere. The radius also covers the
// centre's rounding to float and is rounded up, so the stored sphere still contains them.
void page_sphere(AssembledPage& out) {
  auto& rec = out.record;
  double c[3], r = 0;
  for (int a = 0; a < 3; ++a) c[a] = 0.5 * (out.lo[a] + out.hi[a]);
  for (const auto& m : out.meshlets) {
    double d2 = 0;
    for (int a = 0; a < 3; ++a) d2 += (double(m.center[a]) - c[a]) * (double(m.center[a]) - c[a]);
    r = std::max(r, std::sqrt(d2) + m.radius);
  }
  double shift2 = 0;
  for (int a = 0; a < 3; ++a) {
    rec.sphere[a] = float(c[a]);
    shift2 += (double(rec.sphere[a]) - c[a]) * (double(rec.sphere[a]) - c[a]);
  }
  rec.sphere[3] = std::nextafter(float(r + std::sqrt(shift2)), INFINITY);
}

// Builds one page (record, meshlet records, compressed payload) from its planned meshlets. Runs
// on the worker pool: touches only `w` and `out`.
void assemble_page(const MeshInput& mesh, const std::vector<MeshletChunk>& chunks, const std::vector<MeshletRef>& refs,
                   const PagePlan& plan, const MeshConvertOptions& o, PageWorker& w, AssembledPage& out) {
  uint32_t V = 0, T = 0;
  for (size_t i = plan.first; i < plan.first + plan.count; ++i) {
    const auto& m = chunks[refs[i].chunk].meshlets[refs[i].meshlet];
    V += m.vertex_count;
    T += m.triangle_count;
  }
  const PageLayout lay = page_layout(o.positions, o.normals, V, T);
  w.raw.assign(lay.size, 0);
  // Source positions of the page's vertices, in page order.
  float lo[3] = {INFINITY, INFINITY, INFINITY}, hi[3] = {-INFINITY, -INFINITY, -INFINITY};
  gather_positions(mesh, chunks, refs, plan, V, w, lo, hi);
  auto& rec = out.record;
  rec = {};
  rec.part = plan.part;
  rec.meshlet_count = uint32_t(plan.count);
  rec.vertex_count = V;
  rec.triangle_count = T;
  rec.normals_offset = lay.normals_offset;
  rec.indices_offset = lay.indices_offset;
  rec.decoded_size = lay.size;
  // Positions (decoded copy kept for the bounds).
  encode_positions(o, V, lo, hi, w, out);
  decoded_box(o, V, lo, w, out);
  // Normals, indices, meshlet records.
  write_meshlets(mesh, chunks, refs, plan, o, lay, w, out);
  page_sphere(out);
  rec.codec = uint8_t(w.encoder.encode(w.raw.data(), w.raw.size(), out.payload));
  rec.stored_size = uint32_t(out.payload.size());
  rec.checksum = checksum64(out.payload.data(), out.payload.size());
}

// Welds each STL range (corners that share nothing with the rest), rewriting the indices to the
// welded vertices.
void weld_stl_ranges(MeshInput& mesh, double weld_tolerance, MeshConvertSummary& s) {
  std::vector<uint32_t> remap;
  for (const auto& [b, e] : mesh.weld_ranges) {
    // The STL reader appends a range's corners and its facets' indices in step, so the indices
    // hold the run b, b+1, .., e-1 once (the range shares nothing): the welder then writes its
    // remap straight over that run, with no second array of 4 bytes per corner.
    const size_t n = size_t(e - b);
    const auto run = std::find(mesh.triangles.begin(), mesh.triangles.end(), uint32_t(b));
    const size_t f = size_t(run - mesh.triangles.begin());
    bool in_step = n > 0 && f + n <= mesh.triangles.size();
    for (size_t i = 0; in_step && i < n; ++i) in_step = mesh.triangles[f + i] == uint32_t(b + i);
    if (in_step) {
      s.welded += weld_vertices(mesh.positions, b, e, weld_tolerance, &mesh.triangles[f]);
      continue;
    }
    remap.resize(n);
    s.welded += weld_vertices(mesh.positions, b, e, weld_tolerance, remap.data());
    tbb::parallel_for(tbb::blocked_range<size_t>(0, mesh.triangles.size(), 1 << 16),
                      [&](const tbb::blocked_range<size_t>& r) {
                        for (size_t i = r.begin(); i < r.end(); ++i) {
                          const uint32_t v = mesh.triangles[i];
                          if (v >= b && v < e) mesh.triangles[i] = remap[v - b];
                        }
                      });
  }
}

// Drops degenerate triangles, part by part (stable), and the parts left empty. Returns the
// number of triangles kept.
size_t drop_degenerate(MeshInput& mesh, MeshConvertSummary& s) {
  size_t out = 0;
  for (auto& part : mesh.parts) {
    const size_t first = out;
    for (uint64_t t = part.first_triangle; t < part.first_triangle + part.triangle_count; ++t) {
      const uint32_t* tri = &mesh.triangles[t * 3];
      const bool degenerate = tri[0] == tri[1] || tri[1] == tri[2] || tri[0] == tri[2] ||
                              zero_area(&mesh.positions[size_t(tri[0]) * 3], &mesh.positions[size_t(tri[1]) * 3],
                                        &mesh.positions[size_t(tri[2]) * 3]);
      if (degenerate) {
        ++s.degenerate;
        continue;
      }
      if (out != t) std::memmove(&mesh.triangles[out * 3], tri, 12);
      ++out;
    }
    part.first_triangle = first;
    part.triangle_count = out - first;
  }
  mesh.triangles.resize(out * 3);
  mesh.triangles.shrink_to_fit();
  std::erase_if(mesh.parts, [](const MeshInput::Part& p) { return p.triangle_count == 0; });
  return out;
}

// Keeps only the vertices the remaining triangles use, in their order: STL corners welded away
// (five of six on a closed surface) and vertices of dropped triangles would otherwise cost
// their positions, normals and the clusterizer's per-vertex tables for nothing.
void drop_unused_vertices(MeshInput& mesh, bool had_normals, MeshConvertSummary& s) {
  const size_t nv_in = mesh.positions.size() / 3;
  {
    std::vector<uint32_t> renumber(nv_in, 0);
    for (uint32_t v : mesh.triangles) renumber[v] = 1;
    uint32_t next = 0;
    for (size_t v = 0; v < nv_in; ++v) {
      if (!renumber[v]) continue;
      if (next != v) {
        std::memcpy(&mesh.positions[size_t(next) * 3], &mesh.positions[v * 3], 12);
        if (had_normals) std::memcpy(&mesh.normals[size_t(next) * 3], &mesh.normals[v * 3], 12);
      }
      renumber[v] = next++;
    }
    tbb::parallel_for(tbb::blocked_range<size_t>(0, mesh.triangles.size(), 1 << 16),
                      [&](const tbb::blocked_range<size_t>& r) {
                        for (size_t i = r.begin(); i < r.end(); ++i) mesh.triangles[i] = renumber[mesh.triangles[i]];
                      });
    s.vertices = next;
  }
  // Shrunk after the renumbering table is gone (the shrink copies, so the two would add up).
  mesh.positions.resize(size_t(s.vertices) * 3);
  mesh.positions.shrink_to_fit();
  if (had_normals) {
    mesh.normals.resize(size_t(s.vertices) * 3);
    mesh.normals.shrink_to_fit();
  }
}

// Normals with creases (tools/crease_normals.h) where the file gave none; the file's are kept.
void fill_crease_normals(MeshInput& mesh, bool from_file, const NormalOptions& n, MeshConvertSummary& s) {
  std::vector<bool> fixed;
  if (from_file) {
    fixed.resize(mesh.positions.size() / 3);
    for (size_t v = 0; v < fixed.size(); ++v) fixed[v] = !std::isnan(mesh.normals[v * 3]);
  }
  const CreaseStats st = crease_normals(mesh.positions, mesh.normals, mesh.triangles, n.crease_angle, fixed);
  s.split_vertices = st.split;
  s.vertices += st.split;
  s.crease_angle = n.crease_angle;
  s.normal_source = from_file ? sok::NormalSource::kMixed : sok::NormalSource::kAreaWeighted;
}

// Normals: the file's where it gave them (unless n.recompute), computed elsewhere: split at
// creases sharper than n.crease_angle, or smooth (area-weighted: the sum of unnormalised face
// normals) at 180 degrees. `triangles` is the number of triangles kept.
void fill_normals(MeshInput& mesh, bool from_file, size_t triangles, const NormalOptions& opt, MeshConvertSummary& s) {
  if (opt.recompute && from_file) {
    mesh.normals.clear();
    from_file = false;
  }
  const size_t nv = mesh.positions.size() / 3;
  bool any_missing = !from_file;
  if (from_file) {
    for (size_t i = 0; i < mesh.normals.size() && !any_missing; ++i) any_missing = std::isnan(mesh.normals[i]);
  }
  if (!any_missing) {
    s.normal_source = sok::NormalSource::kFile;
    return;
  }
  if (opt.crease_angle < 180) return fill_crease_normals(mesh, from_file, opt, s);
  s.crease_angle = 180;
  // Without file normals the sums go straight into the normals (no second array).
  std::vector<float> acc_own;
  if (from_file)
    acc_own.assign(nv * 3, 0.f);
  else
    mesh.normals.assign(nv * 3, 0.f);
  float* acc = from_file ? acc_own.data() : mesh.normals.data();
  for (size_t t = 0; t < triangles; ++t) {
    const uint32_t* tri = &mesh.triangles[t * 3];
    const float* a = &mesh.positions[size_t(tri[0]) * 3];
    const float* b = &mesh.positions[size_t(tri[1]) * 3];
    const float* c = &mesh.positions[size_t(tri[2]) * 3];
    const float e1[3] = {b[0] - a[0], b[1] - a[1], b[2] - a[2]}, e2[3] = {c[0] - a[0], c[1] - a[1], c[2] - a[2]};
    const float n[3] = {e1[1] * e2[2] - e1[2] * e2[1], e1[2] * e2[0] - e1[0] * e2[2], e1[0] * e2[1] - e1[1] * e2[0]};
    for (int k = 0; k < 3; ++k)
      for (int q = 0; q < 3; ++q) acc[size_t(tri[k]) * 3 + q] += n[q];
  }
  for (size_t v = 0; v < nv; ++v) {
    float* n = &mesh.normals[v * 3];
    if (from_file && !std::isnan(n[0])) continue;
    const float a[3] = {acc[v * 3], acc[v * 3 + 1], acc[v * 3 + 2]};  // may alias n
    const float l = std::sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2]);
    for (int q = 0; q < 3; ++q) n[q] = l > 0 && std::isfinite(l) ? a[q] / l : (q == 2 ? 1.f : 0.f);
  }
  s.normal_source = from_file ? sok::NormalSource::kMixed : sok::NormalSource::kAreaWeighted;
}

}  // namespace

Status prepare_mesh(MeshInput& mesh, double weld_tolerance, const NormalOptions& normals, MeshConvertSummary& s) {
  s.input_triangles = mesh.triangles.size() / 3;
  s.polygons = mesh.polygons;
  // Weld the ranges that share nothing.
  weld_stl_ranges(mesh, weld_tolerance, s);
  // Drop degenerate triangles, part by part (stable).
  const size_t out = drop_degenerate(mesh, s);
  s.triangles = out;
  // Keep only the vertices the remaining triangles use.
  const bool had_normals = !mesh.normals.empty();
  drop_unused_vertices(mesh, had_normals, s);
  mesh.weld_ranges.clear();  // vertex numbers changed; welding is done
  // Normals: the file's where it gave them, area-weighted elsewhere.
  fill_normals(mesh, had_normals, out, normals, s);
  return Status::ok();
}

namespace {

// Reads every input into one mesh (a part per file / group / solid, names cut to fit the part
// record) and prepares it. An input without faces, or no triangle left, is an error.
Status read_mesh(const std::vector<std::string>& inputs, const MeshConvertOptions& o, MeshInput& mesh,
                 MeshConvertSummary& s) {
  for (const auto& path : inputs) {
    const size_t before = mesh.parts.size();
    SOKUDO_TRY(read_mesh_file(path, file_stem(path, "mesh"), mesh));
    s.descriptions.push_back(mesh.description);
    if (mesh.parts.size() == before) return error(ErrorCode::kFormat, path + ": holds no faces");
  }
  for (auto& p : mesh.parts) {
    if (p.name.size() > 63) p.name.resize(63);
  }
  s.input_bytes = mesh.bytes_read;
  SOKUDO_TRY(prepare_mesh(mesh, o.weld_tolerance, o.normal_options, s));
  if (s.triangles == 0) {
    return error(ErrorCode::kFormat, inputs[0] + (inputs.size() > 1 ? " (and the other inputs)" : "") +
                                         ": no triangles left after dropping " + std::to_string(s.degenerate) +
                                         " degenerate ones");
  }
  return Status::ok();
}

// Plans part pi's pages: runs of consecutive meshlets (spatial order), each as long as its layout
// stays within the page budget; a page takes at least one meshlet.
std::vector<PagePlan> plan_pages(const std::vector<MeshletChunk>& chunks, const std::vector<MeshletRef>& refs,
                                 const MeshConvertOptions& o, uint32_t pi) {
  const uint32_t page_budget = sok::kMeshPageBytes;
  std::vector<PagePlan> plan;
  uint32_t V = 0, T = 0;
  size_t first = 0;
  for (size_t i = 0; i < refs.size(); ++i) {
    const auto& m = chunks[refs[i].chunk].meshlets[refs[i].meshlet];
    const bool full =
        i > first && page_layout(o.positions, o.normals, V + m.vertex_count, T + m.triangle_count).size > page_budget;
    if (full) {
      plan.push_back({pi, first, i - first});
      first = i;
      V = T = 0;
    }
    V += m.vertex_count;
    T += m.triangle_count;
  }
  if (first < refs.size()) plan.push_back({pi, first, refs.size() - first});
  return plan;
}

// Distinct vertices of a part: one pass marking them with `mark` (new for every call), so the
// marks left by earlier calls need no clearing.
uint64_t part_vertex_count(const MeshInput& mesh, const MeshInput::Part& part, uint32_t mark,
                           std::vector<uint32_t>& part_mark) {
  if (part_mark.size() < mesh.positions.size() / 3) part_mark.resize(mesh.positions.size() / 3, 0);
  uint64_t count = 0;
  for (uint64_t i = part.first_triangle * 3; i < (part.first_triangle + part.triangle_count) * 3; ++i) {
    const uint32_t v = mesh.triangles[i];
    if (part_mark[v] != mark) {
      part_mark[v] = mark;
      ++count;
    }
  }
  return count;
}

// Appends the first bn assembled pages of the batch, in page order: payload to the writer, page
// and meshlet records to the tables, their box into plo/phi and their triangles to the progress.
Status append_pages(std::vector<AssembledPage>& batch, size_t bn, MeshRun& run, ArchiveWriter& writer,
                    MeshConvertSummary& s, double (&plo)[3], double (&phi)[3]) {
  for (size_t i = 0; i < bn; ++i) {
    auto& pg = batch[i];
    auto off = writer.append_payload(pg.payload.data(), pg.payload.size());
    if (!off) return off.status();
    pg.record.offset = *off;
    pg.record.first_meshlet = uint32_t(run.meshlets.size());
    const uint32_t page_index = uint32_t(run.pages.size());
    for (auto& m : pg.meshlets) {
      m.page = page_index;
      run.radius_sum += m.radius;
      run.meshlets.push_back(m);
    }
    run.pages.push_back(pg.record);
    s.meshlet_vertices += pg.record.vertex_count;
    s.payload_bytes += pg.payload.size();
    run.max_error = std::max(run.max_error, pg.max_error);
    for (int a = 0; a < 3; ++a) {
      plo[a] = std::min(plo[a], pg.lo[a]);
      phi[a] = std::max(phi[a], pg.hi[a]);
    }
    run.units_done += pg.record.triangle_count;
  }
  return Status::ok();
}

// Clusters part pi of `mesh` into meshlets, plans their pages, then assembles them on the pool
// kPageBatch at a time (so only a batch of pages is held in memory) and appends them, in order,
// to the part being written.
Status add_part_pages(const MeshInput& mesh, uint32_t pi, MeshRun& run, ArchiveWriter& writer, MeshConvertSummary& s) {
  const MeshConvertOptions& o = run.o;
  const auto& part = mesh.parts[pi];
  const size_t nv = mesh.positions.size() / 3;
  auto tb = Clock::now();
  const uint64_t units_base = run.units_done.load();
  const std::span<const uint32_t> indices(&mesh.triangles[part.first_triangle * 3], part.triangle_count * 3);
  auto chunks = build_meshlets(mesh.positions.data(), nv, indices, o.meshlets, [&](uint64_t d) {
    if (o.progress) o.progress(units_base + d, run.total_units);
  });
  run.units_done += part.triangle_count;
  s.build_seconds += since(tb);
  auto tw = Clock::now();
  // Flatten and plan pages: consecutive meshlets (spatial order) up to the page budget.
  std::vector<MeshletRef> refs;
  for (uint32_t c = 0; c < chunks.size(); ++c)
    for (uint32_t m = 0; m < chunks[c].meshlets.size(); ++m) refs.push_back({c, m});
  const std::vector<PagePlan> plan = plan_pages(chunks, refs, o, uint32_t(run.parts.size()));
  sok::MeshPartRecord& pr = run.part;
  pr.page_count += uint32_t(plan.size());
  pr.meshlet_count += uint32_t(refs.size());
  pr.triangle_count += part.triangle_count;
  pr.vertex_count += part_vertex_count(mesh, part, ++run.mark, run.part_mark);
  std::vector<AssembledPage> batch;
  for (size_t b0 = 0; b0 < plan.size(); b0 += kPageBatch) {
    const size_t bn = std::min(kPageBatch, plan.size() - b0);
    batch.resize(bn);
    tbb::parallel_for(tbb::blocked_range<size_t>(0, bn, 1), [&](const tbb::blocked_range<size_t>& r) {
      PageWorker& w = run.workers.local();
      for (size_t i = r.begin(); i < r.end(); ++i) assemble_page(mesh, chunks, refs, plan[b0 + i], o, w, batch[i]);
    });
    SOKUDO_TRY(append_pages(batch, bn, run, writer, s, run.part_lo, run.part_hi));
    if (o.progress) o.progress(run.units_done.load(), run.total_units);
  }
  s.write_seconds += since(tw);
  return Status::ok();
}

// Completes the summary from the tables and appends the mesh object: its parameters, then the
// part, page and meshlet tables (an object's sections follow it contiguously).
Status write_mesh_object(const MeshRun& run, MeshConvertSummary& s, ArchiveWriter& writer) {
  const MeshConvertOptions& o = run.o;
  s.parts = uint32_t(run.parts.size());
  s.pages = uint32_t(run.pages.size());
  s.meshlets = run.meshlets.size();
  s.mean_radius = run.meshlets.empty() ? 0 : run.radius_sum / double(run.meshlets.size());
  s.position_error = run.max_error;
  for (int a = 0; a < 3; ++a) {
    s.bounds_min[a] = run.lo[a];
    s.bounds_max[a] = run.hi[a];
  }
  sok::MeshParams p{};
  p.part_count = s.parts;
  p.page_count = s.pages;
  p.meshlet_count = s.meshlets;
  p.vertex_count = s.vertices;
  p.triangle_count = s.triangles;
  p.meshlet_vertex_count = s.meshlet_vertices;
  p.degenerate_count = s.degenerate;
  p.welded_count = s.welded;
  p.max_vertices = o.meshlets.max_vertices;
  p.max_triangles = o.meshlets.max_triangles;
  p.position_format = uint8_t(o.positions);
  p.normal_format = uint8_t(o.normals);
  p.normal_source = uint8_t(s.normal_source);
  p.crease_angle = s.crease_angle;
  p.split_vertex_count = s.split_vertices;
  p.codec = uint8_t(o.codec);
  for (int a = 0; a < 3; ++a) {
    p.bounds_min[a] = run.lo[a];
    p.bounds_max[a] = run.hi[a];
  }
  p.position_error_bound = run.max_error;
  p.mean_sphere_radius = s.mean_radius;
  p.weld_tolerance = o.weld_tolerance;
  p.input_bytes = s.input_bytes;
  auto obj = writer.add_object(o.object_name, sok::ObjectKind::kMesh, &p, sizeof p);
  if (!obj) return obj.status();
  const auto& parts = run.parts;
  const auto& pages = run.pages;
  const auto& meshlets = run.meshlets;
  auto r1 = writer.add_section(uint32_t(sok::MeshSection::kMeshParts), parts.data(), parts.size(),
                               sizeof(sok::MeshPartRecord));
  if (!r1) return r1.status();
  auto r2 = writer.add_section(uint32_t(sok::MeshSection::kMeshPages), pages.data(), pages.size(),
                               sizeof(sok::MeshPageRecord));
  if (!r2) return r2.status();
  auto r3 = writer.add_section(uint32_t(sok::MeshSection::kMeshlets), meshlets.data(), meshlets.size(),
                               sizeof(sok::MeshletRecord));
  if (!r3) return r3.status();
  return Status::ok();
}

}  // namespace

MeshObjectWriter::MeshObjectWriter(const MeshConvertOptions& o, uint64_t triangles, uint64_t units_before)
    : run_(std::make_unique<MeshRun>(o, units_before, units_before + triangles * 2)) {}
MeshObjectWriter::~MeshObjectWriter() = default;

void MeshObjectWriter::begin_part(const std::string& name) {
  MeshRun& run = *run_;
  run.part = {};
  std::strncpy(run.part.name, name.c_str(), sizeof run.part.name - 1);
  run.part.first_page = uint32_t(run.pages.size());
  run.part.first_meshlet = uint32_t(run.meshlets.size());
  for (int a = 0; a < 3; ++a) {
    run.part_lo[a] = INFINITY;
    run.part_hi[a] = -INFINITY;
  }
}

Status MeshObjectWriter::add(const MeshInput& mesh, uint32_t pi, ArchiveWriter& writer, MeshConvertSummary& s) {
  return add_part_pages(mesh, pi, *run_, writer, s);
}

void MeshObjectWriter::end_part() {
  MeshRun& run = *run_;
  if (run.part.meshlet_count == 0) return;
  for (int a = 0; a < 3; ++a) {
    run.part.bounds_min[a] = float(run.part_lo[a]);
    run.part.bounds_max[a] = float(run.part_hi[a]);
    run.lo[a] = std::min(run.lo[a], run.part_lo[a]);
    run.hi[a] = std::max(run.hi[a], run.part_hi[a]);
  }
  run.parts.push_back(run.part);
}

Status MeshObjectWriter::finish(MeshConvertSummary& s, ArchiveWriter& writer) {
  return write_mesh_object(*run_, s, writer);
}

Result<MeshConvertSummary> convert_mesh(const std::vector<std::string>& inputs, const MeshConvertOptions& o,
                                        ArchiveWriter& writer) {
  MeshConvertSummary s;
  s.object_name = o.object_name;
  auto t0 = Clock::now();
  MeshInput mesh;
  SOKUDO_TRY(read_mesh(inputs, o, mesh, s));
  s.read_seconds = since(t0);

  MeshObjectWriter object(o, s.triangles);
  for (uint32_t pi = 0; pi < mesh.parts.size(); ++pi) {
    object.begin_part(mesh.parts[pi].name);
    SOKUDO_TRY(object.add(mesh, pi, writer, s));
    object.end_part();
  }
  SOKUDO_TRY(object.finish(s, writer));
  return s;
}

}  // namespace sokudo
