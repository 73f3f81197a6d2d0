#include "tools/mesh_out_of_core.h"

#include <tbb/task_group.h>

#include <algorithm>
#include <chrono>
#include <cctype>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <type_traits>
#include <unordered_map>
#include <utility>

#include "formats/archive/file_name.h"
#include "tools/cell_spill.h"
#include "tools/vertex_key.h"
#include "tools/vertex_welder.h"

namespace sokudo {

namespace {

using Clock = std::chrono::steady_clock;
double since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

// A filed facet: its number and nine coordinates; then, when an input is indexed, three vertex
// numbers (UINT32_MAX for STL facets) and, when an input has normals, nine normal components.
struct RecordLayout {
  bool vertices = false, normals = false;
  static constexpr size_t kVerticesAt = 8 + 36;
  size_t normals_at() const { return kVerticesAt + (vertices ? 12 : 0); }
  size_t bytes() const { return normals_at() + (normals ? 36 : 0); }
};
constexpr size_t kSamples = size_t(1) << 20;
constexpr uint32_t kMaxCellsPerAxis = 1024;

// One part's cell grid: cubes of edge h from lo, n per axis, numbered from `base` x fastest.
struct PartGrid {
  std::string name;
  uint64_t facets = 0;
  double lo[3] = {INFINITY, INFINITY, INFINITY}, hi[3] = {-INFINITY, -INFINITY, -INFINITY};
  double h = 0;  // 0: one cell
  uint32_t n[3] = {1, 1, 1};
  uint32_t base = 0;
  uint64_t cells() const { return uint64_t(n[0]) * n[1] * n[2]; }
  uint32_t cell(const float* p) const {
    uint32_t c[3] = {0, 0, 0};
    for (int a = 0; a < 3; ++a) {
      const double t = h > 0 ? (double(p[a]) - lo[a]) / h : 0;
      c[a] = t <= 0 ? 0 : uint32_t(std::min(double(n[a] - 1), std::floor(t)));
    }
    return base + uint32_t((uint64_t(c[2]) * n[1] + c[1]) * n[0] + c[0]);
  }
};

struct Sample {
  uint32_t part;
  float p[3];
};

// The first input whose parts share vertices (OBJ groups), and the first of those with a facet
// lacking a normal on some corner (the converter computes those).
struct SharedParts {
  std::string any, lacking_normals;
};

bool lacks_normal(const FacetCorners& f) {
  return !f.normals || std::any_of(f.normals, f.normals + 9, [](float x) { return std::isnan(x); });
}

struct Survey {
  std::vector<PartGrid> parts;
  RecordLayout layout;
  std::vector<Sample> samples;  // a uniform sample (deterministic) of facet centroids / vertices
  uint64_t points = 0;          // offered to the sample
  uint64_t facets = 0;          // filed by the partition
  SharedParts shared;
};

uint64_t mix(uint64_t x) {  // splitmix64
  x += 0x9e3779b97f4a7c15ull;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ull;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebull;
  return x ^ (x >> 31);
}

// Registers the parts of `mesh` (read from inputs after parts[first - 1]) up to `local`.
void register_parts(const MeshInput& mesh, size_t first, size_t local, std::vector<PartGrid>& parts) {
  while (parts.size() <= first + local) parts.push_back({mesh.parts[parts.size() - first].name.substr(0, 63)});
}

// Streams every input through `sink(facet, global part)`, registering the parts as they appear;
// fills the summary's input fields when `s` is given. `faces(mesh, part, declared)`, when given,
// is called where an indexed file's faces begin (its vertices read); returning false stops
// reading that file there. `shared`, when given, is filled (SharedParts).
template <class Sink, class Faces>
Status stream_inputs(const std::vector<std::string>& inputs, std::vector<PartGrid>& parts, MeshConvertSummary* s,
                     Sink&& sink, Faces&& faces, SharedParts* shared = nullptr) {
  size_t first = 0;
  for (const auto& path : inputs) {
    MeshInput mesh;
    bool stopped = false, lacks = false;
    mesh.facet_sink = [&](const FacetCorners& facet, size_t local) -> Status {
      register_parts(mesh, first, local, parts);
      if (shared) lacks |= lacks_normal(facet);
      return sink(facet, first + local);
    };
    if constexpr (!std::is_same_v<std::decay_t<Faces>, std::nullptr_t>) {
      mesh.faces_begin = [&](uint64_t declared) -> Status {
        register_parts(mesh, first, mesh.parts.size() - 1, parts);
        if (faces(mesh, first + mesh.parts.size() - 1, declared)) return Status::ok();
        stopped = true;
        return error(ErrorCode::kAborted, "(stopped at the faces)");
      };
    }
    const Status st = read_mesh_file(path, file_stem(path, "mesh"), mesh);
    if (!st.is_ok() && !(stopped && st.code() == ErrorCode::kAborted)) return st;
    if (mesh.parts.empty()) return error(ErrorCode::kFormat, path + ": holds no faces");
    if (!stopped) register_parts(mesh, first, mesh.parts.size() - 1, parts);
    if (shared && mesh.parts_share_vertices) {
      if (shared->any.empty()) shared->any = path;
      if (shared->lacking_normals.empty() && lacks) shared->lacking_normals = path;
    }
    first = parts.size();
    if (s) {
      s->descriptions.push_back(mesh.description);
      s->input_bytes += mesh.bytes_read;
      s->polygons += mesh.polygons;
    }
  }
  return Status::ok();
}

void widen(PartGrid& g, const float* p) {
  for (int a = 0; a < 3; ++a) {
    g.lo[a] = std::min(g.lo[a], double(p[a]));
    g.hi[a] = std::max(g.hi[a], double(p[a]));
  }
}

// Offers p to the sample: a reservoir over every point offered, deterministic.
void offer(Survey& sv, size_t part, const float* p) {
  const Sample smp{uint32_t(part), {p[0], p[1], p[2]}};
  const uint64_t i = sv.points++;
  if (sv.samples.size() < kSamples) {
    sv.samples.push_back(smp);
  } else if (const uint64_t j = mix(i) % (i + 1); j < kSamples) {
    sv.samples[j] = smp;
  }
}

// Pass 1: bounds and facet counts per part and a sample of where the facets are: STL and OBJ
// facets' centroids; for a PLY file its vertices, read up to its faces, which are not read
// (their number is the header's: exact for triangles, a floor for polygons).
Status survey(const std::vector<std::string>& inputs, Survey& sv) {
  sv.samples.reserve(kSamples);
  auto facet = [&](const FacetCorners& f, size_t part) {
    const float* v = f.positions;
    sv.layout.vertices |= f.vertices != nullptr;
    sv.layout.normals |= f.normals != nullptr;
    float c[3];
    for (int a = 0; a < 3; ++a) c[a] = float((double(v[a]) + v[3 + a] + v[6 + a]) / 3);
    for (int k = 0; k < 3; ++k) widen(sv.parts[part], v + k * 3);
    offer(sv, part, c);
    ++sv.parts[part].facets;
    return Status::ok();
  };
  auto faces = [&](const MeshInput& mesh, size_t part, uint64_t declared) {
    sv.layout.vertices = true;
    sv.layout.normals |= !mesh.normals.empty();
    sv.parts[part].facets += declared;
    for (size_t v = 0; v < mesh.positions.size() / 3; ++v) {
      widen(sv.parts[part], &mesh.positions[v * 3]);
      offer(sv, part, &mesh.positions[v * 3]);
    }
    return false;
  };
  return stream_inputs(inputs, sv.parts, nullptr, facet, faces, &sv.shared);
}

// The largest cell's facets under grid g, estimated from the part's samples.
double largest_estimate(const PartGrid& g, const std::vector<const Sample*>& samples) {
  std::unordered_map<uint32_t, uint32_t> count;
  uint32_t most = 0;
  for (const Sample* p : samples) most = std::max(most, ++count[g.cell(p->p)]);
  return samples.empty() ? 0 : double(most) * double(g.facets) / double(samples.size());
}

// Halves part g's cube edge until the sample says no cell exceeds `target` facets.
void choose_grid(PartGrid& g, const std::vector<const Sample*>& samples, uint64_t target) {
  const double extent = std::max({g.hi[0] - g.lo[0], g.hi[1] - g.lo[1], g.hi[2] - g.lo[2]});
  if (g.facets <= target || !(extent > 0)) return;
  g.h = extent;
  for (;;) {
    PartGrid finer = g;
    finer.h = g.h / 2;
    for (int a = 0; a < 3; ++a)
      finer.n[a] = uint32_t(std::clamp(std::ceil((g.hi[a] - g.lo[a]) / finer.h), 1.0, double(kMaxCellsPerAxis)));
    if (std::max({finer.n[0], finer.n[1], finer.n[2]}) >= kMaxCellsPerAxis) return;
    g = finer;
    if (largest_estimate(g, samples) <= double(target)) return;
  }
}

// Grids for every part, numbered one after another.
Status plan_cells(Survey& sv, uint64_t target) {
  std::vector<std::vector<const Sample*>> by_part(sv.parts.size());
  for (const auto& smp : sv.samples) by_part[smp.part].push_back(&smp);
  uint64_t base = 0;
  for (size_t p = 0; p < sv.parts.size(); ++p) {
    choose_grid(sv.parts[p], by_part[p], target);
    sv.parts[p].base = uint32_t(base);
    base += sv.parts[p].cells();
    if (base > 0xffffffffull) return error(ErrorCode::kOutOfRange, "out-of-core mesh: more than 2^32 cells");
  }
  std::vector<Sample>().swap(sv.samples);
  return Status::ok();
}

// Pass 2: every facet under each cell that holds one of its corners. Progress: one unit a facet
// of the three per facet the conversion counts.
Status partition(const std::vector<std::string>& inputs, Survey& sv, CellSpill& spill, const MeshConvertOptions& o,
                 MeshConvertSummary& s) {
  uint64_t seq = 0;
  std::vector<PartGrid> seen;
  const RecordLayout lay = sv.layout;
  uint64_t expected = 0;
  for (const auto& g : sv.parts) expected += g.facets;
  const Status st = stream_inputs(
      inputs, seen, &s,
      [&](const FacetCorners& facet, size_t part) -> Status {
        const PartGrid& g = sv.parts[part];
        const float* v = facet.positions;
        unsigned char rec[8 + 36 + 12 + 36];
        std::memcpy(rec, &seq, 8);
        std::memcpy(rec + 8, v, 36);
        if (lay.vertices) {
          const uint32_t none[3] = {UINT32_MAX, UINT32_MAX, UINT32_MAX};
          std::memcpy(rec + RecordLayout::kVerticesAt, facet.vertices ? facet.vertices : none, 12);
        }
        if (lay.normals) {
          float nan9[9];
          std::fill(nan9, nan9 + 9, std::nanf(""));
          std::memcpy(rec + lay.normals_at(), facet.normals ? facet.normals : nan9, 36);
        }
        if ((++seq & 0xfffff) == 0 && o.progress) o.progress(seq, expected * 3);
        const uint32_t c0 = g.cell(v), c1 = g.cell(v + 3), c2 = g.cell(v + 6);
        SOKUDO_TRY(spill.add(c0, rec));
        if (c1 != c0) SOKUDO_TRY(spill.add(c1, rec));
        if (c2 != c0 && c2 != c1) SOKUDO_TRY(spill.add(c2, rec));
        return Status::ok();
      },
      nullptr);
  sv.facets = seq;
  return st;
}

// A corner's normal handed from the cell holding the corner to the cell owning its facet.
struct CornerNormal {
  uint64_t facet;
  uint32_t corner;
  float n[3];
  bool operator<(const CornerNormal& o) const { return facet != o.facet ? facet < o.facet : corner < o.corner; }
};
using NormalMail = std::unordered_map<uint32_t, std::vector<CornerNormal>>;

// A cell's facets as read back: facet numbers, corners, the cell of every corner.
struct CellFacets {
  std::vector<uint64_t> facet;
  std::vector<float> corners;
  std::vector<uint32_t> vertex;  // per corner, when the layout has them
  std::vector<float> normals;    // per corner, when the layout has them
  std::vector<uint32_t> cell;
  uint32_t owner(size_t i) const { return std::max({cell[i * 3], cell[i * 3 + 1], cell[i * 3 + 2]}); }
  // STL facets (no file vertex numbers) weld by coordinates; a cell holds one part, one file.
  bool welds_by_position() const { return vertex.empty() || vertex[0] == UINT32_MAX; }
};

Status load_cell(const CellSpill& spill, uint32_t bucket, const PartGrid& g, RecordLayout lay, CellFacets& f) {
  std::vector<unsigned char> raw;
  SOKUDO_TRY(spill.read(bucket, raw));
  const size_t rb = lay.bytes(), n = raw.size() / rb;
  f.facet.resize(n);
  f.corners.resize(n * 9);
  f.cell.resize(n * 3);
  if (lay.vertices) f.vertex.resize(n * 3);
  if (lay.normals) f.normals.resize(n * 9);
  for (size_t i = 0; i < n; ++i) {
    const unsigned char* r = &raw[i * rb];
    std::memcpy(&f.facet[i], r, 8);
    std::memcpy(&f.corners[i * 9], r + 8, 36);
    if (lay.vertices) std::memcpy(&f.vertex[i * 3], r + RecordLayout::kVerticesAt, 12);
    if (lay.normals) std::memcpy(&f.normals[i * 9], r + lay.normals_at(), 36);
    for (int k = 0; k < 3; ++k) f.cell[i * 3 + k] = g.cell(&f.corners[i * 9 + k * 3]);
  }
  return Status::ok();
}

// Each corner's representative: the first corner of the same file vertex (indexed inputs, which
// the in-memory path does not weld either), else of bitwise-equal coordinates (STL).
void weld_corners(const CellFacets& f, const std::vector<float>& positions, std::vector<uint32_t>& remap) {
  const size_t corners = f.facet.size() * 3;
  remap.resize(corners);
  if (f.welds_by_position()) {
    weld_vertices(positions, 0, corners, 0, remap.data());
    return;
  }
  std::unordered_map<uint32_t, uint32_t> first;
  first.reserve(corners / 2);
  for (size_t c = 0; c < corners; ++c) remap[c] = first.try_emplace(f.vertex[c], uint32_t(c)).first->second;
}

// Welds the cell's corners (weld_corners), drops degenerate facets (counted where owned) and
// computes normals as the in-memory path does. kept[j]: the facet of cm's triangle j.
Status weld_cell(CellFacets& f, uint32_t bucket, const MeshConvertOptions& o, MeshInput& cm,
                 std::vector<uint32_t>& kept, MeshConvertSummary& s, MeshConvertSummary& cell_summary) {
  const size_t n = f.facet.size();
  std::vector<uint32_t> remap;
  cm.positions = f.corners;
  cm.normals = f.normals;
  weld_corners(f, cm.positions, remap);
  std::vector<unsigned char> seen(n * 3, 0);
  uint64_t owned_corners = 0, distinct = 0;  // of owned facets: corners, welded positions
  for (size_t i = 0; i < n; ++i) {
    const uint32_t* t = &remap[i * 3];
    const float* p = &cm.positions[0];
    const bool degenerate = t[0] == t[1] || t[1] == t[2] || t[0] == t[2] ||
                            zero_area(p + size_t(t[0]) * 3, p + size_t(t[1]) * 3, p + size_t(t[2]) * 3);
    const bool owned = f.owner(i) == bucket;
    if (owned) {
      owned_corners += 3;
      for (int k = 0; k < 3; ++k) distinct += !std::exchange(seen[t[k]], 1);
    }
    if (degenerate) {
      s.degenerate += owned;
      continue;
    }
    cm.triangles.insert(cm.triangles.end(), t, t + 3);
    kept.push_back(uint32_t(i));
  }
  if (f.welds_by_position()) s.welded += owned_corners - distinct;  // as the in-memory path counts, within the cell
  cm.parts.push_back({"cell", 0, kept.size()});
  return prepare_mesh(cm, 0, o.normal_options, cell_summary);
}

// The cell's owned facets with their corners' normals (from cm where the corner lies in this
// cell, from the mail otherwise), welded by position and normal into `out`; the normals of this
// cell's corners of facets owned later are mailed to their owners. A corner inside the cell is
// its cm vertex (cm holds no two vertices of equal position and normal); one outside is keyed by
// position and mailed normal.
Status owned_mesh(const CellFacets& f, const MeshInput& cm, const std::vector<uint32_t>& kept, uint32_t bucket,
                  NormalMail& mail, MeshInput& out) {
  std::vector<CornerNormal> inbox;
  if (auto it = mail.find(bucket); it != mail.end()) {
    inbox = std::move(it->second);
    mail.erase(it);
  }
  std::sort(inbox.begin(), inbox.end());
  std::vector<uint32_t> id_of(cm.positions.size() / 3, UINT32_MAX);
  std::unordered_map<VertexKey, uint32_t, VertexKeyHash> outside;
  auto add_vertex = [&](const float* p, const float* n) {
    out.positions.insert(out.positions.end(), p, p + 3);
    out.normals.insert(out.normals.end(), n, n + 3);
    return uint32_t(out.positions.size() / 3 - 1);
  };
  for (size_t j = 0; j < kept.size(); ++j) {
    const size_t i = kept[j];
    const uint32_t owner = f.owner(i);
    for (int k = 0; k < 3; ++k) {
      const uint32_t v = cm.triangles[j * 3 + k];
      const float *p = &cm.positions[size_t(v) * 3], *n = &cm.normals[size_t(v) * 3];
      const bool inside = f.cell[i * 3 + k] == bucket;
      if (owner != bucket) {
        if (inside) mail[owner].push_back({f.facet[i], uint32_t(k), {n[0], n[1], n[2]}});
        continue;
      }
      if (inside) {
        if (id_of[v] == UINT32_MAX) id_of[v] = add_vertex(p, n);
        out.triangles.push_back(id_of[v]);
        continue;
      }
      const CornerNormal want{f.facet[i], uint32_t(k), {}};
      const auto hit = std::lower_bound(inbox.begin(), inbox.end(), want);
      if (hit == inbox.end() || hit->facet != want.facet || hit->corner != want.corner)
        return error(ErrorCode::kInternal, "out-of-core mesh: a corner's normal was not passed on");
      VertexKey key;
      std::memcpy(key.v, p, 12);
      std::memcpy(key.v + 3, hit->n, 12);
      const auto [it, fresh] = outside.try_emplace(key, 0);
      if (fresh) it->second = add_vertex(p, hit->n);
      out.triangles.push_back(it->second);
    }
  }
  return Status::ok();
}

struct CellRun {
  const MeshConvertOptions& o;
  RecordLayout layout;
  const CellSpill& spill;
  MeshObjectWriter& object;
  ArchiveWriter& writer;
  NormalMail mail;
};

// A cell read back, welded and given normals: what needs no other cell (prepare_cell runs on the
// pool while the previous cell is finished). Its counts go into `counts` until finish_cell.
struct PreparedCell {
  const PartGrid* grid = nullptr;
  uint32_t bucket = 0;
  CellFacets f;
  MeshInput cm;
  std::vector<uint32_t> kept;
  MeshConvertSummary counts;
};

Status prepare_cell(const CellRun& run, const PartGrid& g, uint32_t bucket, PreparedCell& c) {
  c = {};
  c.grid = &g;
  c.bucket = bucket;
  SOKUDO_TRY(load_cell(run.spill, bucket, g, run.layout, c.f));
  MeshConvertSummary normals;
  SOKUDO_TRY(weld_cell(c.f, bucket, run.o, c.cm, c.kept, c.counts, normals));
  c.counts.normal_source = normals.normal_source;
  c.counts.crease_angle = normals.crease_angle;
  c.counts.split_vertices = normals.split_vertices;
  c.counts.largest_cell = c.f.facet.size();
  return Status::ok();
}

// Finishes a prepared cell, in cell order: the normals mailed to it and by it, its owned facets'
// meshlets and pages.
Status finish_cell(CellRun& run, PreparedCell& c, MeshConvertSummary& s) {
  MeshInput owned;
  SOKUDO_TRY(owned_mesh(c.f, c.cm, c.kept, c.bucket, run.mail, owned));
  s.degenerate += c.counts.degenerate;
  s.welded += c.counts.welded;
  s.largest_cell = std::max(s.largest_cell, c.counts.largest_cell);
  s.normal_source = c.counts.normal_source;
  s.crease_angle = c.counts.crease_angle;
  s.split_vertices += c.counts.split_vertices;
  const uint64_t triangles = owned.triangles.size() / 3;
  c.f = {};
  c.cm = {};
  if (triangles == 0) return Status::ok();
  ++s.cells;
  owned.parts.push_back({c.grid->name, 0, triangles});
  s.triangles += triangles;
  s.vertices += owned.positions.size() / 3;
  return run.object.add(owned, 0, run.writer, s);
}

// Every cell in order, part by part; cell k + 1 is prepared on the pool while cell k is finished.
Status convert_cells(CellRun& run, const std::vector<PartGrid>& parts, const std::vector<uint32_t>& buckets,
                     MeshConvertSummary& s) {
  std::vector<std::pair<size_t, uint32_t>> jobs;  // part, bucket
  size_t b = 0;
  for (size_t p = 0; p < parts.size(); ++p)
    for (; b < buckets.size() && buckets[b] < parts[p].base + parts[p].cells(); ++b) jobs.push_back({p, buckets[b]});
  PreparedCell cur, next;
  if (!jobs.empty()) SOKUDO_TRY(prepare_cell(run, parts[jobs[0].first], jobs[0].second, cur));
  size_t open = 0;  // parts begun so far
  for (size_t i = 0; i < jobs.size(); ++i) {
    for (; open <= jobs[i].first; ++open) {
      if (open > 0) run.object.end_part();
      run.object.begin_part(parts[open].name);
    }
    tbb::task_group tg;
    Status ahead = Status::ok();
    if (i + 1 < jobs.size())
      tg.run([&] { ahead = prepare_cell(run, parts[jobs[i + 1].first], jobs[i + 1].second, next); });
    const Status done = finish_cell(run, cur, s);
    tg.wait();
    SOKUDO_TRY(done);
    SOKUDO_TRY(ahead);
    std::swap(cur, next);
  }
  for (; open < parts.size(); ++open) {
    if (open > 0) run.object.end_part();
    run.object.begin_part(parts[open].name);
  }
  if (!parts.empty()) run.object.end_part();
  return Status::ok();
}

}  // namespace

WholeMeshEstimate estimate_whole_mesh(const std::vector<std::string>& inputs) {
  WholeMeshEstimate e;
  for (const auto& path : inputs) {
    std::string lower = path;
    for (auto& c : lower) c = char(std::tolower(static_cast<unsigned char>(c)));
    const bool gz = lower.size() > 3 && lower.compare(lower.size() - 3, 3, ".gz") == 0;
    if (gz) lower.resize(lower.size() - 3);
    auto ends = [&](const char* x) {
      const size_t n = std::strlen(x);
      return lower.size() >= n && lower.compare(lower.size() - n, n, x) == 0;
    };
    std::error_code ec;
    const double size = double(std::filesystem::file_size(path, ec)) * (gz ? 4 : 1);
    if (ec) continue;  // the conversion names the missing file
    const double per_byte = ends(".stl") ? 64.0 / 50 : ends(".ply") ? 64.0 / 19 : 64.0 / 30;
    e.streams = e.streams && (ends(".stl") || ends(".ply"));
    e.bytes += uint64_t(size * per_byte);
  }
  return e;
}

uint64_t automatic_mesh_memory(const WholeMeshEstimate& e, uint64_t physical_bytes) {
  if (!e.streams || physical_bytes == 0 || e.bytes <= physical_bytes / 2) return 0;
  return std::max<uint64_t>(physical_bytes / 4, uint64_t(64) << 20);
}

Result<MeshConvertSummary> convert_mesh_out_of_core(const std::vector<std::string>& inputs, const MeshConvertOptions& o,
                                                    const OutOfCoreOptions& ooc, const std::string& destination,
                                                    ArchiveWriter& writer) {
  const uint64_t memory_bytes = ooc.memory_bytes;
  if (o.weld_tolerance > 0)
    return error(ErrorCode::kInvalidArgument,
                 "--weld-tolerance needs the whole mesh; out-of-core conversion (--memory) welds bitwise only");
  MeshConvertSummary s;
  s.object_name = o.object_name;
  const auto t0 = Clock::now();
  Survey sv;
  SOKUDO_TRY(survey(inputs, sv));
  const std::string& computed = o.normal_options.recompute ? sv.shared.any : sv.shared.lacking_normals;
  if (!computed.empty())
    return error(ErrorCode::kUnsupported,
                 computed +
                     ": groups that share vertices, with normals to compute: out of core a group's cells are "
                     "converted on their own, the whole mesh averages a shared vertex's normal over every group; "
                     "convert it without --memory, or with a normal (vn) on every corner");
  s.read_seconds = since(t0);
  const auto t1 = Clock::now();
  const uint64_t target = ooc.cell_triangles ? ooc.cell_triangles : memory_bytes / 2 / kCellBytesPerTriangle;
  SOKUDO_TRY(plan_cells(sv, std::max<uint64_t>(1, target)));
  auto spill = CellSpill::create(destination, sv.layout.bytes(), memory_bytes / 4);
  if (!spill) return spill.status();
  SOKUDO_TRY(partition(inputs, sv, **spill, o, s));
  s.input_triangles = sv.facets;
  SOKUDO_TRY((*spill)->finish());
  s.spill_bytes = (*spill)->bytes_written();
  s.spill_runs = (*spill)->runs();
  s.cut_triangles = s.spill_bytes / sv.layout.bytes() - sv.facets;
  s.partition_seconds = since(t1);
  MeshObjectWriter object(o, sv.facets, sv.facets);
  CellRun run{o, sv.layout, **spill, object, writer, {}};
  SOKUDO_TRY(convert_cells(run, sv.parts, (*spill)->buckets(), s));
  if (s.triangles == 0)
    return error(ErrorCode::kFormat,
                 inputs[0] + ": no triangles left after dropping " + std::to_string(s.degenerate) + " degenerate ones");
  SOKUDO_TRY(object.finish(s, writer));
  return s;
}

}  // namespace sokudo
