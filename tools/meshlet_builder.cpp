// Sources: meshoptimizer 0.18 (Kapoulkine; meshopt_buildMeshlets, meshopt_computeMeshletBounds,
// src/clusterizer.cpp), E. Welzl, "Smallest enclosing disks (balls and ellipsoids)" (1991), G. Wihlidal, "Optimizing
// the Graphics Pipeline with Compute", GDC 2016 (cluster cone culling), niagara (Kapoulkine; meshlet cone / sphere
// culling in mesh shaders).
#include "tools/meshlet_builder.h"

#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_invoke.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <cassert>
#include <cmath>

namespace sokudo {

namespace {

struct TriRef {
  float c[3];
  uint32_t tri;
};

// Median bisection along the longest axis of the centroids' box, until ranges hold <= leaf.
void bisect(TriRef* b, TriRef* e, size_t leaf) {
  const size_t n = size_t(e - b);
  if (n <= leaf) return;
  float lo[3] = {b->c[0], b->c[1], b->c[2]}, hi[3] = {lo[0], lo[1], lo[2]};
  for (TriRef* p = b; p != e; ++p) {
    for (int a = 0; a < 3; ++a) {
      lo[a] = std::min(lo[a], p->c[a]);
      hi[a] = std::max(hi[a], p->c[a]);
    }
  }
  int axis = 0;
  for (int a = 1; a < 3; ++a)
    if (hi[a] - lo[a] > hi[axis] - lo[axis]) axis = a;
  TriRef* mid = b + n / 2;
  std::nth_element(b, mid, e, [axis](const TriRef& x, const TriRef& y) {
    return x.c[axis] < y.c[axis] || (x.c[axis] == y.c[axis] && x.tri < y.tri);
  });
  if (n > 65536)
    tbb::parallel_invoke([&] { bisect(b, mid, leaf); }, [&] { bisect(mid, e, leaf); });
  else {
    bisect(b, mid, leaf);
    bisect(mid, e, leaf);
  }
}

void leaves(size_t begin, size_t n, size_t leaf, std::vector<std::pair<size_t, size_t>>& out) {
  if (n <= leaf) {
    out.push_back({begin, n});
    return;
  }
  leaves(begin, n / 2, leaf, out);
  leaves(begin + n / 2, n - n / 2, leaf, out);
}

// An implicit kd-tree over a chunk's triangles, which bisect() left in kd order: node i covers
// [begin, end), its children split at begin + n / 2 exactly as bisect did. Boxes bound the
// centroids; alive counts let queries skip used triangles (meshopt's kdtree does the same).
struct KdTree {
  static constexpr uint32_t kLeaf = 8;
  std::vector<float> box;       // per node: min xyz, max xyz
  std::vector<uint32_t> alive;  // per node: unused triangles below
  const float* cone = nullptr;  // per triangle: centroid xyz first
  const uint8_t* used = nullptr;
  uint32_t n = 0;

  uint32_t build(uint32_t node, uint32_t b, uint32_t e) {
    if (box.size() < size_t(node + 1) * 6) {
      box.resize(size_t(node + 1) * 6);
      alive.resize(node + 1);
    }
    float* bx = &box[size_t(node) * 6];
    if (e - b <= kLeaf) {
      for (int a = 0; a < 3; ++a) {
        bx[a] = INFINITY;
        bx[3 + a] = -INFINITY;
      }
      for (uint32_t t = b; t < e; ++t)
        for (int a = 0; a < 3; ++a) {
          bx[a] = std::min(bx[a], cone[size_t(t) * 6 + a]);
          bx[3 + a] = std::max(bx[3 + a], cone[size_t(t) * 6 + a]);
        }
      alive[node] = e - b;
      return node;
    }
    const uint32_t mid = b + (e - b) / 2;
    const uint32_t last = std::max(build(2 * node + 1, b, mid), build(2 * node + 2, mid, e));
    bx = &box[size_t(node) * 6];
    const float* l = &box[size_t(2 * node + 1) * 6];
    const float* r = &box[size_t(2 * node + 2) * 6];
    for (int a = 0; a < 3; ++a) {
      bx[a] = std::min(l[a], r[a]);
      bx[3 + a] = std::max(l[3 + a], r[3 + a]);
    }
    alive[node] = e - b;
    return last;
  }
  void init(const float* c, const uint8_t* u, uint32_t count) {
    cone = c;
    used = u;
    n = count;
    box.clear();
    alive.clear();
    if (n) build(0, 0, n);
  }
  void remove(uint32_t t) {
    uint32_t node = 0, b = 0, e = n;
    for (;;) {
      --alive[node];
      if (e - b <= kLeaf) return;
      const uint32_t mid = b + (e - b) / 2;
      if (t < mid) {
        node = 2 * node + 1;
        e = mid;
      } else {
        node = 2 * node + 2;
        b = mid;
      }
    }
  }
  void nearest(uint32_t node, uint32_t b, uint32_t e, const float* p, float& best_d, uint32_t& best) const {
    if (alive[node] == 0) return;
    const float* bx = &box[size_t(node) * 6];
    float d = 0;
    for (int a = 0; a < 3; ++a) {
      const float q = p[a] < bx[a] ? bx[a] - p[a] : p[a] > bx[3 + a] ? p[a] - bx[3 + a] : 0.f;
      d += q * q;
    }
    if (d >= best_d) return;
    if (e - b <= kLeaf) {
      for (uint32_t t = b; t < e; ++t) {
        if (used[t]) continue;
        const float* c = &cone[size_t(t) * 6];
        const float dd = (c[0] - p[0]) * (c[0] - p[0]) + (c[1] - p[1]) * (c[1] - p[1]) + (c[2] - p[2]) * (c[2] - p[2]);
        if (dd < best_d) {
          best_d = dd;
          best = t;
        }
      }
      return;
    }
    const uint32_t mid = b + (e - b) / 2;
    // Visit the nearer child first.
    const float* l = &box[size_t(2 * node + 1) * 6];
    float dl = 0;
    for (int a = 0; a < 3; ++a) {
      const float q = p[a] < l[a] ? l[a] - p[a] : p[a] > l[3 + a] ? p[a] - l[3 + a] : 0.f;
      dl += q * q;
    }
    if (dl <= 0) {
      nearest(2 * node + 1, b, mid, p, best_d, best);
      nearest(2 * node + 2, mid, e, p, best_d, best);
    } else {
      nearest(2 * node + 2, mid, e, p, best_d, best);
      nearest(2 * node + 1, b, mid, p, best_d, best);
    }
  }
};

struct Scratch {
  KdTree kd;
  std::vector<uint64_t> keys;
  std::vector<TriRef> tmp;
  std::vector<uint32_t> stamp;    // global vertex -> local id, UINT32_MAX when unused
  std::vector<uint32_t> globals;  // local id -> global vertex
  std::vector<float> pos;         // local positions
  std::vector<uint32_t> idx;      // local indices of the chunk
  // Clusterizer state, per local vertex / triangle.
  std::vector<uint32_t> adj_offset, adj, live, vstamp;
  std::vector<uint8_t> vslot, used;
  std::vector<float> cone;  // per triangle: centroid xyz, unit normal xyz
  // Per triangle, kept up to date as vertices join the current meshlet (so scoring a candidate
  // reads one record instead of its three vertices' states).
  struct TriState {
    uint32_t stamp;    // meshlet that last met the triangle
    uint8_t in;        // its vertices in that meshlet
    uint8_t dangling;  // one of its vertices has no other unused triangle
    uint8_t used;      // in a meshlet already (a copy of Scratch::used, read with the rest)
  };
  std::vector<TriState> tri;
  // Candidates: unused triangles touching the meshlet, with their centroid and normal inline,
  // filed by priority (extra, below). A candidate whose priority improves is filed again; the
  // entry left behind is stale and dropped when its list is next scanned.
  struct Candidate {
    float c[3], n[3];
    uint32_t t;
  };
  static constexpr int kPriorities = 4;
  std::vector<Candidate> frontier[kPriorities];
  // meshopt's priority: 0 no new vertex, 1 a dangling triangle, 2 / 3 one / two new vertices.
  static uint32_t priority(const TriState& st) {
    const uint32_t fresh = 3u - st.in;
    return fresh == 0 ? 0 : st.dangling ? 1 : fresh + 1;
  }
};

// Adjacency (CSR: the triangles of local vertex v are adj[adj_offset[v], adj_offset[v + 1]), in
// triangle order) and each vertex's live count (its unused triangles; all of them at first).
void build_adjacency(Scratch& s, uint32_t T, uint32_t V) {
  s.adj_offset.assign(V + 1, 0);
  for (uint32_t v : s.idx) ++s.adj_offset[v + 1];
  for (uint32_t v = 0; v < V; ++v) s.adj_offset[v + 1] += s.adj_offset[v];
  s.live.assign(s.adj_offset.begin(), s.adj_offset.end() - 1);  // used as fill cursor first
  s.adj.resize(s.idx.size());
  for (uint32_t t = 0; t < T; ++t)
    for (int k = 0; k < 3; ++k) s.adj[s.live[s.idx[t * 3 + k]]++] = t;
  for (uint32_t v = 0; v < V; ++v) s.live[v] = s.adj_offset[v + 1] - s.adj_offset[v];
}

// Triangle centroids and unit normals (s.cone); returns the expected meshlet radius, that of
// max_triangles triangles of the mean area (the scale of the score's distance term).
float triangle_cones(Scratch& s, uint32_t T, uint32_t max_triangles) {
  s.cone.resize(size_t(T) * 6);
  double area_sum = 0;
  for (uint32_t t = 0; t < T; ++t) {
    const float* a = &s.pos[size_t(s.idx[t * 3]) * 3];
    const float* b = &s.pos[size_t(s.idx[t * 3 + 1]) * 3];
    const float* c = &s.pos[size_t(s.idx[t * 3 + 2]) * 3];
    const float e1[3] = {b[0] - a[0], b[1] - a[1], b[2] - a[2]}, e2[3] = {c[0] - a[0], c[1] - a[1], c[2] - a[2]};
    float n[3] = {e1[1] * e2[2] - e1[2] * e2[1], e1[2] * e2[0] - e1[0] * e2[2], e1[0] * e2[1] - e1[1] * e2[0]};
    const float l = std::sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
    area_sum += 0.5 * l;
    const float inv = l > 0 ? 1.f / l : 0.f;
    float* q = &s.cone[size_t(t) * 6];
    for (int k = 0; k < 3; ++k) {
      q[k] = (a[k] + b[k] + c[k]) * (1.f / 3.f);
      q[3 + k] = n[k] * inv;
    }
  }
  return std::max(1e-30f, float(std::sqrt(area_sum / std::max<uint32_t>(T, 1) * max_triangles) * 0.5));
}

// Resets the per-triangle and per-vertex clusterizer state for a chunk of T triangles and V
// vertices: nothing used, no vertex in a meshlet, no candidates; a triangle dangles from the
// start when it is the only one at one of its vertices.
void reset_growth_state(Scratch& s, uint32_t T, uint32_t V) {
  s.used.assign(T, 0);
  s.kd.init(s.cone.data(), s.used.data(), T);
  s.vstamp.assign(V, UINT32_MAX);
  s.vslot.resize(V);
  s.tri.assign(T, Scratch::TriState{UINT32_MAX, 0, 0, 0});
  for (uint32_t v = 0; v < V; ++v) {
    if (s.live[v] == 1) s.tri[s.adj[s.adj_offset[v]]].dangling = 1;
  }
  for (auto& f : s.frontier) f.clear();
}

// Files triangle u in the frontier list of its current priority, centroid and normal inline.
// (inline: it runs for every filing, and GCC would otherwise keep it out of line.)
inline void file_candidate(Scratch& s, uint32_t u) {
  const float* q = &s.cone[size_t(u) * 6];
  s.frontier[Scratch::priority(s.tri[u])].push_back({{q[0], q[1], q[2]}, {q[3], q[4], q[5]}, u});
}

// An empty meshlet starting at the chunk's current ends.
BuiltMeshlet empty_meshlet(const MeshletChunk& out) {
  return {uint32_t(out.vertices.size()), uint32_t(out.triangles.size() / 3), 0, 0};
}

// The state of one chunk's meshlet growth, shared by greedy_meshlets' steps (by reference: the
// steps work on the scratch vectors in place).
struct Growth {
  Scratch& s;
  MeshletChunk& out;
  const uint32_t T;
  const float cw, distance_weight;    // the score's weights of normal spread and distance
  BuiltMeshlet cur;                   // the meshlet growing
  uint32_t id = 0;                    // its stamp (in vstamp and TriState::stamp)
  float acc[6] = {0, 0, 0, 0, 0, 0};  // sums of its triangles' centroids and unit normals
  uint32_t cursor = 0;                // every triangle before it is used
  uint32_t emitted = 0;               // triangles in meshlets so far
  uint32_t pending = UINT32_MAX;      // the seed the last closed meshlet chose for the next
};

// Vertex v joins the current meshlet: it takes the next local slot, and each unused triangle
// around it becomes a candidate (first meeting) or, with one more vertex in, is filed again
// should its priority change.
void join_vertex(Growth& g, uint32_t v) {
  Scratch& s = g.s;
  const uint32_t id = g.id;
  s.vstamp[v] = id;
  s.vslot[v] = uint8_t(g.cur.vertex_count++);
  g.out.vertices.push_back(s.globals[v]);
  for (uint32_t j = s.adj_offset[v]; j < s.adj_offset[v + 1]; ++j) {
    const uint32_t u = s.adj[j];
    if (s.used[u]) continue;
    auto& st = s.tri[u];
    if (st.stamp != id) {
      st.stamp = id;
      st.in = 1;
      file_candidate(s, u);
    } else {
      const uint32_t before = Scratch::priority(st);
      ++st.in;
      if (Scratch::priority(st) != before) file_candidate(s, u);
    }
  }
}

// A triangle at v was used: v has one unused triangle fewer. When one is left it now dangles
// (taking it next leaves no lone triangle at v); it is filed again only if it is a candidate
// of the current meshlet whose priority changed.
void drop_live(Growth& g, uint32_t v) {
  Scratch& s = g.s;
  if (--s.live[v] != 1) return;
  for (uint32_t j = s.adj_offset[v]; j < s.adj_offset[v + 1]; ++j) {
    const uint32_t u = s.adj[j];
    if (!s.used[u]) {
      auto& st = s.tri[u];
      const uint32_t before = Scratch::priority(st);
      st.dangling = 1;
      if (st.stamp == g.id && Scratch::priority(st) != before) file_candidate(s, u);
      break;
    }
  }
}

// Adds triangle t to the current meshlet: marks it used (state, kd-tree), joins its new vertices,
// updates the live counts, writes its local indices and adds it to the centroid / normal sums.
void add_triangle(Growth& g, uint32_t t) {
  Scratch& s = g.s;
  s.used[t] = 1;
  s.tri[t].used = 1;
  s.kd.remove(t);
  ++g.emitted;
  for (int k = 0; k < 3; ++k) {
    const uint32_t v = s.idx[t * 3 + k];
    if (s.vstamp[v] != g.id) join_vertex(g, v);
    drop_live(g, v);
    g.out.triangles.push_back(s.vslot[v]);
  }
  ++g.cur.triangle_count;
  const float* q = &s.cone[size_t(t) * 6];
  for (int k = 0; k < 6; ++k) g.acc[k] += q[k];
}

// Closes the current meshlet (if it has triangles) and starts an empty one: a new stamp, zero
// sums, and no candidates (every frontier entry belonged to the closed one).
void flush_meshlet(Growth& g) {
  if (g.cur.triangle_count == 0) return;
  g.out.meshlets.push_back(g.cur);
  ++g.id;
  g.cur = empty_meshlet(g.out);
  std::fill(g.acc, g.acc + 6, 0.f);
  for (auto& f : g.s.frontier) f.clear();
}

// The first triangle of a new meshlet: the seed the closed one chose, or (for the first meshlet,
// or should that seed be used) the first unused triangle in chunk order.
uint32_t take_seed(Growth& g) {
  uint32_t seed = g.pending;
  if (seed == UINT32_MAX || g.s.used[seed]) {
    while (g.s.used[g.cursor]) ++g.cursor;
    seed = g.cursor;
  }
  g.pending = UINT32_MAX;
  return seed;
}

// The current meshlet's mean centroid and the direction of its summed normals (zero should they
// cancel out), as the score measures them.
struct MeshletCentre {
  float c[3], n[3];
};
MeshletCentre meshlet_centre(const Growth& g) {
  MeshletCentre m;
  const float inv = 1.f / float(g.cur.triangle_count);
  m.c[0] = g.acc[0] * inv;
  m.c[1] = g.acc[1] * inv;
  m.c[2] = g.acc[2] * inv;
  const float nl = std::sqrt(g.acc[3] * g.acc[3] + g.acc[4] * g.acc[4] + g.acc[5] * g.acc[5]);
  const float ninv = nl > 0 ? 1.f / nl : 0.f;
  m.n[0] = g.acc[3] * ninv;
  m.n[1] = g.acc[4] * ninv;
  m.n[2] = g.acc[5] * ninv;
  return m;
}

// A triangle to add next and the number of vertices it would add; t = UINT32_MAX: none.
struct Pick {
  uint32_t t, fresh;
};

// The best candidate: the best priority list with a live entry wins outright; within it, the
// lowest score (on a tie, the entry met first). Entries that went stale (used, or filed again
// under a better priority) are dropped on the way, the list's last entry taking their place.
Pick best_candidate(Growth& g, const MeshletCentre& m) {
  Scratch& s = g.s;
  const float cx = m.c[0], cy = m.c[1], cz = m.c[2];
  const float ax = m.n[0], ay = m.n[1], az = m.n[2];
  const float cw = g.cw, distance_weight = g.distance_weight;
  Pick best{UINT32_MAX, 0};
  float best_score = INFINITY;
  for (uint32_t k = 0; k < Scratch::kPriorities && best.t == UINT32_MAX; ++k) {
    auto& list = s.frontier[k];
    for (size_t i = 0; i < list.size();) {
      const Scratch::Candidate& e = list[i];
      const uint32_t t = e.t;
      const Scratch::TriState st = s.tri[t];
      if (st.used || Scratch::priority(st) != k) {  // used, or filed again under a better priority
        list[i] = list.back();
        list.pop_back();
        continue;
      }
      ++i;
      const float dx = e.c[0] - cx, dy = e.c[1] - cy, dz = e.c[2] - cz;
      const float spread = e.n[0] * ax + e.n[1] * ay + e.n[2] * az;
      const float conef = std::max(1.f - spread * cw, 1e-3f);
      const float score = (1.f + std::sqrt(dx * dx + dy * dy + dz * dz) * distance_weight) * conef;
      if (score < best_score) {
        best.t = t;
        best_score = score;
        best.fresh = 3u - st.in;
      }
    }
  }
  return best;
}

// The meshlet's island is used up: like meshopt, continue with the unused triangle whose
// centroid is nearest to the meshlet's centre (kd-tree query).
Pick nearest_unused(const Growth& g, const MeshletCentre& m) {
  const Scratch& s = g.s;
  Pick best{UINT32_MAX, 0};
  float best_d = INFINITY;
  s.kd.nearest(0, 0, g.T, m.c, best_d, best.t);
  assert(best.t != UINT32_MAX);
  const uint32_t* tri = &s.idx[size_t(best.t) * 3];
  best.fresh = (s.vstamp[tri[0]] != g.id) + (s.vstamp[tri[1]] != g.id) + (s.vstamp[tri[2]] != g.id);
  return best;
}

// Like meshopt's topological re-selection, the next meshlet starts at the candidate with the
// fewest unused triangles left around its vertices (ties: fewest new vertices), so meshlets grow
// from the used region's edge instead of leaving slivers between them; `best` when no candidate
// is live. (Ranking by unused triangles before new vertices, unlike meshopt, gave rounder
// meshlets on every mesh of scripts/bench-meshlets.) Reads the frontier: call before the flush.
uint32_t next_seed(const Growth& g, uint32_t best) {
  const Scratch& s = g.s;
  uint32_t seed = best, seed_live = UINT32_MAX;
  for (uint32_t k = 0; k < Scratch::kPriorities; ++k) {  // in priority order: ties keep the better
    for (const auto& e : s.frontier[k]) {
      const Scratch::TriState st = s.tri[e.t];
      if (st.used || Scratch::priority(st) != k) continue;
      const uint32_t* tri = &s.idx[size_t(e.t) * 3];
      const uint32_t live = s.live[tri[0]] + s.live[tri[1]] + s.live[tri[2]];
      if (live < seed_live) {
        seed = e.t;
        seed_live = live;
      }
    }
  }
  return seed;
}

// Greedy meshlet growth after meshoptimizer 0.18's meshopt_buildMeshlets: the next triangle is the
// candidate that adds the fewest vertices (triangles with a vertex whose other triangles are all
// used count as adding none, so no slivers are left behind), ties broken by meshoptimizer's score
// (distance of the centroid to the meshlet's centre against the expected radius, weighted with
// the normal's spread from the meshlet's average normal by cone_weight). A meshlet closes when
// that candidate does not fit; the next one starts at the candidate with the fewest unused
// triangles around it. When a meshlet's island is used up it continues, like meshopt, at the
// unused triangle nearest to its centre (kd-tree query). Unlike meshopt, the candidates are kept
// in frontier lists by priority (triangles adjacent to the meshlet's vertices, with their
// centroid and normal inline) whose per-triangle state is updated as vertices join, so a step
// scores only the best non-empty priority instead of rescanning every meshlet vertex's triangles.
void greedy_meshlets(Scratch& s, const MeshletOptions& o, MeshletChunk& out) {
  const uint32_t T = uint32_t(s.idx.size() / 3), V = uint32_t(s.globals.size());
  build_adjacency(s, T, V);
  const float expected_radius = triangle_cones(s, T, o.max_triangles);
  const float cw = o.cone_weight;
  const float distance_weight = (1.f - cw) / expected_radius;
  reset_growth_state(s, T, V);

  Growth g{s, out, T, cw, distance_weight, empty_meshlet(out)};
  while (g.emitted < T) {
    if (g.cur.triangle_count == 0) {
      add_triangle(g, take_seed(g));
      continue;
    }
    const MeshletCentre m = meshlet_centre(g);
    Pick best = best_candidate(g, m);
    if (best.t == UINT32_MAX) best = nearest_unused(g, m);
    if (g.cur.vertex_count + best.fresh > o.max_vertices || g.cur.triangle_count + 1 > o.max_triangles) {
      g.pending = next_seed(g, best.t);
      flush_meshlet(g);
      continue;
    }
    add_triangle(g, best.t);
  }
  flush_meshlet(g);
}

uint32_t spread_bits(uint32_t x) {  // 10 bits -> every third bit
  x &= 0x3ff;
  x = (x | (x << 16)) & 0x030000ff;
  x = (x | (x << 8)) & 0x0300f00f;
  x = (x | (x << 4)) & 0x030c30c3;
  x = (x | (x << 2)) & 0x09249249;
  return x;
}

void morton_order(TriRef* refs, size_t n, Scratch& s) {
  float lo[3] = {INFINITY, INFINITY, INFINITY}, hi[3] = {-INFINITY, -INFINITY, -INFINITY};
  for (size_t i = 0; i < n; ++i)
    for (int a = 0; a < 3; ++a) {
      lo[a] = std::min(lo[a], refs[i].c[a]);
      hi[a] = std::max(hi[a], refs[i].c[a]);
    }
  const float ext = std::max({hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2], 1e-30f});
  const float scale = 1023.f / ext;
  s.keys.resize(n);
  for (size_t i = 0; i < n; ++i) {
    uint32_t q[3];
    for (int a = 0; a < 3; ++a) q[a] = uint32_t(std::clamp((refs[i].c[a] - lo[a]) * scale, 0.f, 1023.f));
    s.keys[i] = uint64_t(spread_bits(q[0]) | spread_bits(q[1]) << 1 | spread_bits(q[2]) << 2) << 32 | uint32_t(i);
  }
  std::sort(s.keys.begin(), s.keys.end());
  s.tmp.assign(refs, refs + n);
  for (size_t i = 0; i < n; ++i) refs[i] = s.tmp[uint32_t(s.keys[i])];
}

void cluster_chunk(const float* positions, const uint32_t* indices, TriRef* refs, size_t n, const MeshletOptions& o,
                   Scratch& s, MeshletChunk& out) {
  // Order the chunk's triangles along a Morton curve: neighbours in the order are neighbours in
  // space, which the implicit kd-tree of the island search relies on (cheaper than bisecting on).
  morton_order(refs, n, s);
  s.globals.clear();
  s.pos.clear();
  s.idx.resize(n * 3);
  for (size_t t = 0; t < n; ++t) {
    const uint32_t* tri = indices + size_t(refs[t].tri) * 3;
    for (int k = 0; k < 3; ++k) {
      const uint32_t v = tri[k];
      uint32_t& l = s.stamp[v];
      if (l == UINT32_MAX) {
        l = uint32_t(s.globals.size());
        s.globals.push_back(v);
        s.pos.insert(s.pos.end(), positions + size_t(v) * 3, positions + size_t(v) * 3 + 3);
      }
      s.idx[t * 3 + k] = l;
    }
  }
  greedy_meshlets(s, o, out);
  for (uint32_t v : s.globals) s.stamp[v] = UINT32_MAX;
}

// Smallest enclosing sphere of a meshlet's vertices: Welzl's move-to-front recursion (Welzl,
// "Smallest enclosing disks (balls and ellipsoids)", 1991; the move-to-front form of Gaertner,
// "Fast and robust smallest enclosing balls", ESA 1999), in double. Flat and straight meshlets
// (CAD faces) make the support sets degenerate; those fall back to a smaller support set. The
// caller recomputes the radius exactly around the centre this returns, so a rounding error here
// can only make a sphere less tight, never too small.
class MinSphere {
 public:
  // Returns the squared radius; `c` gets the centre.
  double run(const float* verts, uint32_t n, double c[3]) {
    pts_.resize(n);
    order_.resize(n);
    for (uint32_t i = 0; i < n; ++i) {
      for (int a = 0; a < 3; ++a) pts_[i][a] = verts[i * 3 + a];
      order_[i] = i;
    }
    // A fixed shuffle: the expected linear time of move-to-front assumes no adversarial order
    // (meshlet vertices come in growth order), and a fixed seed keeps archives reproducible.
    uint32_t rng = 0x9e3779b9u ^ n;
    for (uint32_t i = n; i > 1; --i) {
      rng = rng * 1664525u + 1013904223u;
      std::swap(order_[i - 1], order_[(rng >> 8) % i]);
    }
    // Tolerance for "inside": relative to the points' extent, well above double rounding.
    double lo[3] = {INFINITY, INFINITY, INFINITY}, hi[3] = {-INFINITY, -INFINITY, -INFINITY};
    for (const auto& p : pts_)
      for (int a = 0; a < 3; ++a) {
        lo[a] = std::min(lo[a], p[a]);
        hi[a] = std::max(hi[a], p[a]);
      }
    const double ext = std::max({hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]});
    eps2_ = ext * ext * 1e-12;
    support_count_ = 0;
    mtf(n);
    for (int a = 0; a < 3; ++a) c[a] = ball_.c[a];
    return ball_.r2;
  }

 private:
  struct Ball {
    double c[3];
    double r2;  // < 0: empty
  };
  using P = std::array<double, 3>;

  static double dist2(const P& p, const double* c) {
    const double x = p[0] - c[0], y = p[1] - c[1], z = p[2] - c[2];
    return x * x + y * y + z * z;
  }
  bool inside(const Ball& b, const P& p) const { return b.r2 >= 0 && dist2(p, b.c) <= b.r2 + eps2_; }
  static Ball diametral(const P& a, const P& b) {
    Ball r;
    for (int k = 0; k < 3; ++k) r.c[k] = 0.5 * (a[k] + b[k]);
    r.r2 = dist2(a, r.c);
    return r;
  }
  // The smallest of the given balls that holds every point of `s`, else the largest.
  Ball best_of(const Ball* cand, int count, const P* const* s, int m) const {
    int best = -1, largest = 0;
    for (int i = 0; i < count; ++i) {
      if (cand[i].r2 > cand[largest].r2) largest = i;
      bool ok = true;
      for (int j = 0; j < m && ok; ++j) ok = inside(cand[i], *s[j]);
      if (ok && (best < 0 || cand[i].r2 < cand[best].r2)) best = i;
    }
    return cand[best >= 0 ? best : largest];
  }
  Ball from_support() const { return ball_of(support_, support_count_); }
  // Circumscribed ball of points ids[0, count) (all on its boundary).
  Ball ball_of(const uint32_t* ids, int count) const {
    const P* s[4];
    for (int i = 0; i < count; ++i) s[i] = &pts_[ids[i]];
    Ball b{};
    switch (count) {
      case 0:
        b.r2 = -1;
        return b;
      case 1:
        for (int k = 0; k < 3; ++k) b.c[k] = (*s[0])[k];
        b.r2 = 0;
        return b;
      case 2:
        return diametral(*s[0], *s[1]);
      case 3: {
        const P &a = *s[0], &p = *s[1], &q = *s[2];
        const double u[3] = {p[0] - a[0], p[1] - a[1], p[2] - a[2]}, v[3] = {q[0] - a[0], q[1] - a[1], q[2] - a[2]};
        const double w[3] = {u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]};
        const double w2 = w[0] * w[0] + w[1] * w[1] + w[2] * w[2];
        const double u2 = u[0] * u[0] + u[1] * u[1] + u[2] * u[2], v2 = v[0] * v[0] + v[1] * v[1] + v[2] * v[2];
        if (!(w2 > 1e-20 * u2 * v2)) {  // collinear: the widest pair
          const Ball c[3] = {diametral(a, p), diametral(a, q), diametral(p, q)};
          return best_of(c, 3, s, 3);
        }
        // centre = a + (|u|^2 (v x w) + |v|^2 (w x u)) / (2 |w|^2)
        const double vw[3] = {v[1] * w[2] - v[2] * w[1], v[2] * w[0] - v[0] * w[2], v[0] * w[1] - v[1] * w[0]};
        const double wu[3] = {w[1] * u[2] - w[2] * u[1], w[2] * u[0] - w[0] * u[2], w[0] * u[1] - w[1] * u[0]};
        for (int k = 0; k < 3; ++k) b.c[k] = a[k] + (u2 * vw[k] + v2 * wu[k]) / (2 * w2);
        b.r2 = std::max({dist2(a, b.c), dist2(p, b.c), dist2(q, b.c)});
        return b;
      }
      default: {
        const P &a = *s[0], &p = *s[1], &q = *s[2], &r = *s[3];
        const double m[3][3] = {{p[0] - a[0], p[1] - a[1], p[2] - a[2]},
                                {q[0] - a[0], q[1] - a[1], q[2] - a[2]},
                                {r[0] - a[0], r[1] - a[1], r[2] - a[2]}};
        const double rhs[3] = {0.5 * (m[0][0] * m[0][0] + m[0][1] * m[0][1] + m[0][2] * m[0][2]),
                               0.5 * (m[1][0] * m[1][0] + m[1][1] * m[1][1] + m[1][2] * m[1][2]),
                               0.5 * (m[2][0] * m[2][0] + m[2][1] * m[2][1] + m[2][2] * m[2][2])};
        const double c00 = m[1][1] * m[2][2] - m[1][2] * m[2][1], c01 = m[1][2] * m[2][0] - m[1][0] * m[2][2],
                     c02 = m[1][0] * m[2][1] - m[1][1] * m[2][0];
        const double det = m[0][0] * c00 + m[0][1] * c01 + m[0][2] * c02;
        const double lengths = std::sqrt(8 * rhs[0] * rhs[1] * rhs[2]);  // |m0| |m1| |m2|
        if (!(std::fabs(det) > 1e-9 * lengths)) {                        // coplanar: the best ball of three
          Ball c[4];
          for (int drop = 0; drop < 4; ++drop) {
            uint32_t sub[3];
            int k = 0;
            for (int i = 0; i < 4; ++i)
              if (i != drop) sub[k++] = ids[i];
            c[drop] = ball_of(sub, 3);
          }
          return best_of(c, 4, s, 4);
        }
        // Cramer's rule on m x = rhs.
        const double x0 = (rhs[0] * c00 + rhs[1] * (m[0][2] * m[2][1] - m[0][1] * m[2][2]) +
                           rhs[2] * (m[0][1] * m[1][2] - m[0][2] * m[1][1])) /
                          det;
        const double x1 = (rhs[0] * c01 + rhs[1] * (m[0][0] * m[2][2] - m[0][2] * m[2][0]) +
                           rhs[2] * (m[0][2] * m[1][0] - m[0][0] * m[1][2])) /
                          det;
        const double x2 = (rhs[0] * c02 + rhs[1] * (m[0][1] * m[2][0] - m[0][0] * m[2][1]) +
                           rhs[2] * (m[0][0] * m[1][1] - m[0][1] * m[1][0])) /
                          det;
        b.c[0] = a[0] + x0;
        b.c[1] = a[1] + x1;
        b.c[2] = a[2] + x2;
        b.r2 = std::max({dist2(a, b.c), dist2(p, b.c), dist2(q, b.c), dist2(r, b.c)});
        return b;
      }
    }
  }
  // The smallest ball of order_[0, end) with the current support on its boundary.
  void mtf(uint32_t end) {
    ball_ = from_support();
    if (support_count_ == 4) return;
    for (uint32_t i = 0; i < end; ++i) {
      const uint32_t id = order_[i];
      if (inside(ball_, pts_[id])) continue;
      support_[support_count_++] = id;
      mtf(i);
      --support_count_;
      // Move to front: points that were outside once are likely support points.
      std::rotate(order_.begin(), order_.begin() + i, order_.begin() + i + 1);
    }
  }

  std::vector<P> pts_;
  std::vector<uint32_t> order_;
  uint32_t support_[4] = {0, 0, 0, 0};
  int support_count_ = 0;
  double eps2_ = 0;
  Ball ball_{};
};

// Squared distance from cc to the farthest of the meshlet's vertices.
double radius2(const float* verts, uint32_t vcount, const double* cc) {
  double r2 = 0;
  for (uint32_t i = 0; i < vcount; ++i) {
    double d2 = 0;
    for (int a = 0; a < 3; ++a) {
      const double d = double(verts[i * 3 + a]) - cc[a];
      d2 += d * d;
    }
    r2 = std::max(r2, d2);
  }
  return r2;
}

// Centre: the smallest enclosing sphere's, or the box centre should rounding have made that
// one worse; the radius is measured around the chosen centre either way. Returns the squared
// radius; `c` gets the centre.
double sphere_centre(const float* verts, uint32_t vcount, double c[3]) {
  double lo[3] = {INFINITY, INFINITY, INFINITY}, hi[3] = {-INFINITY, -INFINITY, -INFINITY};
  for (uint32_t i = 0; i < vcount; ++i)
    for (int a = 0; a < 3; ++a) {
      lo[a] = std::min(lo[a], double(verts[i * 3 + a]));
      hi[a] = std::max(hi[a], double(verts[i * 3 + a]));
    }
  for (int a = 0; a < 3; ++a) c[a] = 0.5 * (lo[a] + hi[a]);
  double r2 = radius2(verts, vcount, c);
  thread_local MinSphere welzl;
  double wc[3];
  welzl.run(verts, vcount, wc);
  if (std::isfinite(wc[0]) && std::isfinite(wc[1]) && std::isfinite(wc[2])) {
    if (const double wr2 = radius2(verts, vcount, wc); wr2 < r2) {
      r2 = wr2;
      for (int a = 0; a < 3; ++a) c[a] = wc[a];
    }
  }
  return r2;
}

// The bounding sphere in b (float centre, radius rounded up so it holds every vertex); `c` gets
// the exact (double) centre. Returns the double radius, the apex margin's scale.
double bounding_sphere(const float* verts, uint32_t vcount, MeshletBounds& b, double c[3]) {
  const double r2 = sphere_centre(verts, vcount, c);
  for (int a = 0; a < 3; ++a) b.center[a] = float(c[a]);
  // The centre itself was rounded to float: add that rounding to the radius.
  double shift2 = 0;
  for (int a = 0; a < 3; ++a) shift2 += (double(b.center[a]) - c[a]) * (double(b.center[a]) - c[a]);
  const double r = std::sqrt(r2) + std::sqrt(shift2);
  b.radius = std::nextafter(float(r), INFINITY);
  return r;
}

using UnitNormals = std::vector<std::array<double, 4>>;  // unit normal, triangle index

// The unit normals of the triangles with an area (in triangle order) into nrm, and their sum
// into axis.
void unit_normals(const float* verts, const uint8_t* tris, uint32_t tcount, UnitNormals& nrm, double axis[3]) {
  nrm.clear();
  for (uint32_t t = 0; t < tcount; ++t) {
    const float* p0 = verts + size_t(tris[t * 3]) * 3;
    const float* p1 = verts + size_t(tris[t * 3 + 1]) * 3;
    const float* p2 = verts + size_t(tris[t * 3 + 2]) * 3;
    const double e1[3] = {double(p1[0]) - p0[0], double(p1[1]) - p0[1], double(p1[2]) - p0[2]};
    const double e2[3] = {double(p2[0]) - p0[0], double(p2[1]) - p0[1], double(p2[2]) - p0[2]};
    double n[3] = {e1[1] * e2[2] - e1[2] * e2[1], e1[2] * e2[0] - e1[0] * e2[2], e1[0] * e2[1] - e1[1] * e2[0]};
    const double l = std::sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
    if (!(l > 0)) continue;  // zero area: faces nowhere
    for (double& x : n) x /= l;
    nrm.push_back({n[0], n[1], n[2], double(t)});
    for (int a = 0; a < 3; ++a) axis[a] += n[a];
  }
}

// The cosine of the widest angle between axis ax and a normal (1 with no normals).
double widest(const UnitNormals& nrm, const double* ax) {
  double m = 1;
  for (const auto& n : nrm) m = std::min(m, n[0] * ax[0] + n[1] * ax[1] + n[2] * ax[2]);
  return m;
}

// meshoptimizer's axis: the direction of the centre of the smallest sphere around the unit
// normals (in float, as MinSphere takes them). False when that centre has no direction.
bool normal_sphere_axis(const UnitNormals& nrm, double cand[3]) {
  thread_local std::vector<float> unit;
  thread_local MinSphere normal_sphere;
  unit.resize(nrm.size() * 3);
  for (size_t i = 0; i < nrm.size(); ++i)
    for (int a = 0; a < 3; ++a) unit[i * 3 + a] = float(nrm[i][a]);
  double nc[3];
  normal_sphere.run(unit.data(), uint32_t(nrm.size()), nc);
  const double nl = std::sqrt(nc[0] * nc[0] + nc[1] * nc[1] + nc[2] * nc[2]);
  if (!(nl > 0 && std::isfinite(nl))) return false;
  for (int a = 0; a < 3; ++a) cand[a] = nc[a] / nl;
  return true;
}

// Two candidate axes: the mean normal (`axis` holds the normals' sum on entry), and the centre of
// the smallest sphere around the unit normals (meshoptimizer's choice; much tighter when most
// triangles share one direction and a few do not). The one whose widest normal is closer wins
// and is left in `axis`; `al` > 0 says it has a direction. Returns mindp, the cosine of the
// widest normal's angle to it (measured exactly either way), -1 without an axis.
double cone_axis(const UnitNormals& nrm, double axis[3], double& al) {
  al = std::sqrt(axis[0] * axis[0] + axis[1] * axis[1] + axis[2] * axis[2]);
  double mindp = -1;
  if (al > 0) {
    for (int a = 0; a < 3; ++a) axis[a] /= al;
    mindp = widest(nrm, axis);
  }
  double cand[3];
  if (nrm.size() > 1 && normal_sphere_axis(nrm, cand)) {
    if (const double m = widest(nrm, cand); m > mindp) {
      mindp = m;
      for (int a = 0; a < 3; ++a) axis[a] = cand[a];
      al = 1;
    }
  }
  return mindp;
}

// Marks b's cone unusable (cutoff 1), apex at the centre and the axis kept where there is one.
void no_cone(MeshletBounds& b, const double axis[3], double al) {
  for (int a = 0; a < 3; ++a) {
    b.cone_apex[a] = b.center[a];
    b.cone_axis[a] = al > 0 ? float(axis[a]) : 0.f;
  }
  b.cone_cutoff = 1.f;
}

// The apex's distance behind centre c along the axis: the point there lies behind every
// triangle's plane, pushed a little further back (relative to the sphere radius r) to absorb
// float rounding.
double apex_distance(const float* verts, const uint8_t* tris, const UnitNormals& nrm, const double c[3],
                     const double axis[3], double r) {
  double maxt = 0;
  for (const auto& n : nrm) {
    const float* p0 = verts + size_t(tris[size_t(n[3]) * 3]) * 3;
    const double dc = (c[0] - p0[0]) * n[0] + (c[1] - p0[1]) * n[1] + (c[2] - p0[2]) * n[2];
    const double dn = axis[0] * n[0] + axis[1] * n[1] + axis[2] * n[2];
    maxt = std::max(maxt, dc / dn);
  }
  maxt += 1e-5 * (r + 1e-30);
  return maxt;
}

}  // namespace

std::vector<MeshletChunk> build_meshlets(const float* positions, size_t vertex_count, std::span<const uint32_t> indices,
                                         const MeshletOptions& o, const std::function<void(uint64_t)>& progress) {
  assert(o.max_vertices >= 3 && o.max_vertices <= 256 && o.max_triangles >= 1 && o.max_triangles <= 256);
  const size_t tcount = indices.size() / 3;
  std::vector<TriRef> refs(tcount);
  tbb::parallel_for(tbb::blocked_range<size_t>(0, tcount, 65536), [&](const tbb::blocked_range<size_t>& r) {
    for (size_t t = r.begin(); t < r.end(); ++t) {
      const float* a = positions + size_t(indices[t * 3]) * 3;
      const float* b = positions + size_t(indices[t * 3 + 1]) * 3;
      const float* c = positions + size_t(indices[t * 3 + 2]) * 3;
      for (int k = 0; k < 3; ++k) refs[t].c[k] = (a[k] + b[k] + c[k]) * (1.f / 3.f);
      refs[t].tri = uint32_t(t);
    }
  });
  const size_t leaf = std::max<size_t>(o.chunk_triangles, 256);
  bisect(refs.data(), refs.data() + tcount, leaf);
  std::vector<std::pair<size_t, size_t>> ranges;
  if (tcount) leaves(0, tcount, leaf, ranges);
  std::vector<MeshletChunk> chunks(ranges.size());
  tbb::enumerable_thread_specific<Scratch> scratch([&] {
    Scratch s;
    s.stamp.assign(vertex_count, UINT32_MAX);
    return s;
  });
  std::atomic<uint64_t> done{0};
  tbb::parallel_for(tbb::blocked_range<size_t>(0, ranges.size(), 1), [&](const tbb::blocked_range<size_t>& r) {
    Scratch& s = scratch.local();
    for (size_t c = r.begin(); c < r.end(); ++c) {
      cluster_chunk(positions, indices.data(), refs.data() + ranges[c].first, ranges[c].second, o, s, chunks[c]);
      const uint64_t d = done.fetch_add(ranges[c].second) + ranges[c].second;
      if (progress) progress(d);
    }
  });
  return chunks;
}

MeshletBounds compute_meshlet_bounds(const float* verts, uint32_t vcount, const uint8_t* tris, uint32_t tcount) {
  assert(vcount >= 1 && vcount <= 256);
  MeshletBounds b{};
  double c[3];
  const double r = bounding_sphere(verts, vcount, b, c);

  // Normal cone over unit triangle normals.
  double axis[3] = {0, 0, 0};
  thread_local UnitNormals nrm;
  unit_normals(verts, tris, tcount, nrm, axis);
  double al = 0;
  double mindp = cone_axis(nrm, axis, al);
  if (nrm.empty() || !(al > 0)) {
    no_cone(b, axis, al);
    return b;
  }
  // Margin for the float rounding of axis and apex.
  mindp -= 1e-4;
  if (mindp <= 0.1) {
    no_cone(b, axis, al);
    return b;
  }
  // Apex: the point on the axis behind the centre that lies behind every triangle's plane.
  const double maxt = apex_distance(verts, tris, nrm, c, axis, r);
  for (int a = 0; a < 3; ++a) {
    b.cone_axis[a] = float(axis[a]);
    b.cone_apex[a] = float(c[a] - axis[a] * maxt);
  }
  const double cutoff = std::sqrt(1 - mindp * mindp);
  b.cone_cutoff = std::min(1.f, std::nextafter(float(cutoff), INFINITY));
  return b;
}

}  // namespace sokudo
