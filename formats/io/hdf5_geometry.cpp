#include "formats/io/hdf5_geometry.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <optional>

#include "formats/io/hdf5_util.h"
#include "formats/io/volume_geometry.h"

namespace sokudo {

namespace {

// The values of a numeric attribute or dataset (at most 16), as doubles; empty if it is not numeric.
std::vector<double> numbers_of(hid_t obj, bool is_attribute) {
  H5Id type(is_attribute ? H5Aget_type(obj) : H5Dget_type(obj), H5Tclose);
  H5Id space(is_attribute ? H5Aget_space(obj) : H5Dget_space(obj), H5Sclose);
  if (!type.valid() || !space.valid()) return {};
  const H5T_class_t c = H5Tget_class(type.get());
  const hssize_t n = H5Sget_simple_extent_npoints(space.get());
  if ((c != H5T_INTEGER && c != H5T_FLOAT) || n < 1 || n > 16) return {};
  std::vector<double> v(size_t(n), 0.0);
  const herr_t rc = is_attribute ? H5Aread(obj, H5T_NATIVE_DOUBLE, v.data())
                                 : H5Dread(obj, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, v.data());
  return rc < 0 ? std::vector<double>{} : v;
}

std::vector<double> attribute_numbers(hid_t obj, const char* name) {
  if (H5Aexists(obj, name) <= 0) return {};
  H5Id a(H5Aopen(obj, name, H5P_DEFAULT), H5Aclose);
  return a.valid() ? numbers_of(a.get(), true) : std::vector<double>{};
}

std::optional<std::string> attribute_string(hid_t obj, const char* name) {
  if (H5Aexists(obj, name) <= 0) return std::nullopt;
  H5Id a(H5Aopen(obj, name, H5P_DEFAULT), H5Aclose);
  H5Id type(a.valid() ? H5Aget_type(a.get()) : H5I_INVALID_HID, H5Tclose);
  if (!type.valid() || H5Tget_class(type.get()) != H5T_STRING) return std::nullopt;
  H5Id mem(H5Tcopy(H5T_C_S1), H5Tclose);
  H5Tset_cset(mem.get(), H5Tget_cset(type.get()));  // h5py writes UTF-8: HDF5 converts no charset
  if (H5Tis_variable_str(type.get()) > 0) {
    H5Tset_size(mem.get(), H5T_VARIABLE);
    char* s = nullptr;
    if (H5Aread(a.get(), mem.get(), &s) < 0 || !s) return std::nullopt;
    std::string out(s);
    H5free_memory(s);
    return out;
  }
  const size_t n = H5Tget_size(type.get());
  if (n == 0 || n > 4096) return std::nullopt;
  std::string out(n + 1, '\0');
  H5Tset_size(mem.get(), n + 1);
  if (H5Aread(a.get(), mem.get(), out.data()) < 0) return std::nullopt;
  out.resize(std::strlen(out.c_str()));
  return out;
}

// The strings of a string (or string array) attribute, at most 8.
std::vector<std::string> attribute_strings(hid_t obj, const char* name) {
  std::vector<std::string> out;
  if (H5Aexists(obj, name) <= 0) return out;
  H5Id a(H5Aopen(obj, name, H5P_DEFAULT), H5Aclose);
  H5Id type(a.valid() ? H5Aget_type(a.get()) : H5I_INVALID_HID, H5Tclose);
  H5Id space(a.valid() ? H5Aget_space(a.get()) : H5I_INVALID_HID, H5Sclose);
  if (!type.valid() || !space.valid() || H5Tget_class(type.get()) != H5T_STRING) return out;
  const hssize_t n = H5Sget_simple_extent_npoints(space.get());
  if (n < 1 || n > 8) return out;
  H5Id mem(H5Tcopy(H5T_C_S1), H5Tclose);
  H5Tset_cset(mem.get(), H5Tget_cset(type.get()));  // h5py writes UTF-8: HDF5 converts no charset
  if (H5Tis_variable_str(type.get()) > 0) {
    H5Tset_size(mem.get(), H5T_VARIABLE);
    std::vector<char*> s(size_t(n), nullptr);
    if (H5Aread(a.get(), mem.get(), s.data()) < 0) return out;
    for (char* c : s) {
      out.emplace_back(c ? c : "");
      if (c) H5free_memory(c);
    }
    return out;
  }
  const size_t len = H5Tget_size(type.get());
  if (len == 0 || len > 256) return out;
  std::vector<char> buf(size_t(n) * len, '\0');
  H5Tset_size(mem.get(), len);
  H5Tset_strpad(mem.get(), H5T_STR_NULLPAD);
  if (H5Aread(a.get(), mem.get(), buf.data()) < 0) return out;
  for (hssize_t i = 0; i < n; ++i)
    out.emplace_back(std::string(buf.data() + i * len, strnlen(buf.data() + i * len, len)));
  return out;
}

// A 1D numeric dataset of exactly `n` values, or nothing.
std::vector<double> coordinates(hid_t group, const std::string& name, hsize_t n) {
  if (H5Lexists(group, name.c_str(), H5P_DEFAULT) <= 0) return {};
  H5Id d(H5Dopen2(group, name.c_str(), H5P_DEFAULT), H5Dclose);
  H5Id space(d.valid() ? H5Dget_space(d.get()) : H5I_INVALID_HID, H5Sclose);
  H5Id type(d.valid() ? H5Dget_type(d.get()) : H5I_INVALID_HID, H5Tclose);
  if (!space.valid() || !type.valid() || H5Sget_simple_extent_ndims(space.get()) != 1) return {};
  const H5T_class_t c = H5Tget_class(type.get());
  if ((c != H5T_INTEGER && c != H5T_FLOAT) || hsize_t(H5Sget_simple_extent_npoints(space.get())) != n) return {};
  std::vector<double> v(n);
  if (H5Dread(d.get(), H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, v.data()) < 0) return {};
  return v;
}

struct Found {
  std::vector<double> values;
  std::optional<std::string> units;
};

// A numeric dataset at `path` with its `units` attribute, or nothing.
std::optional<Found> dataset_numbers(hid_t file, const std::string& path) {
  if (!is_dataset_at(file, path)) return std::nullopt;
  H5Id d(H5Dopen2(file, path.c_str(), H5P_DEFAULT), H5Dclose);
  if (!d.valid()) return std::nullopt;
  Found f{numbers_of(d.get(), false), attribute_string(d.get(), "units")};
  if (f.values.empty()) return std::nullopt;
  return f;
}

// Applies a unit name to the geometry: canonical name, values scaled; an unknown name is a warning.
void apply_units(Hdf5Geometry& g, const std::optional<std::string>& units, const char* fallback,
                 const std::string& field) {
  const std::string u = units ? *units : fallback;
  if (u.empty()) return;
  auto lu = canonical_length_unit(u);
  if (!lu) {
    g.warnings.push_back(field + ": unit '" + u + "' is not a length unit sokudo knows; the values are kept unitless");
    return;
  }
  g.units = lu->name;
  for (int a = 0; a < 3; ++a) g.spacing[a] *= lu->factor, g.origin[a] *= lu->factor;
  for (double& v : g.axes) v *= lu->factor;
}

// MINC2: voxel i's centre along axis a lies at (start_a + i * step_a) * cosines_a, so the map's
// column a is step_a * cosines_a (a negative step or a rotation kept) and voxel 0's corner is
// the sum of (start_a - step_a / 2) * cosines_a.
bool read_minc2(hid_t file, Hdf5Geometry& g) {
  const char* names[3] = {"xspace", "yspace", "zspace"};
  std::optional<std::string> units;
  bool any = false, aligned = true;
  std::array<double, 9> axes{};
  std::array<double, 3> corner{0, 0, 0};
  for (int a = 0; a < 3; ++a) {
    const std::string path = std::string("/minc-2.0/dimensions/") + names[a];
    std::vector<double> step{1.0}, start{0.0}, cosines;
    if (link_path_exists(file, path)) {
      H5Id obj(H5Oopen(file, path.c_str(), H5P_DEFAULT), H5Oclose);
      if (obj.valid()) {
        if (auto s = attribute_numbers(obj.get(), "step"); s.size() == 1) step = s, any = true;
        if (auto s = attribute_numbers(obj.get(), "start"); s.size() == 1) start = s;
        cosines = attribute_numbers(obj.get(), "direction_cosines");
        if (!units) units = attribute_string(obj.get(), "units");
      }
    }
    std::array<double, 3> dir{0, 0, 0};
    dir[a] = 1;
    if (cosines.size() == 3 && std::hypot(cosines[0], cosines[1], cosines[2]) > 0) {
      const double n = std::hypot(cosines[0], cosines[1], cosines[2]);
      for (int k = 0; k < 3; ++k) dir[k] = cosines[k] / n;
    }
    for (int k = 0; k < 3; ++k) {
      axes[a * 3 + k] = step[0] * dir[k];
      corner[k] += (start[0] - 0.5 * step[0]) * dir[k];
      aligned = aligned && (k == a ? axes[a * 3 + k] > 0 : axes[a * 3 + k] == 0);
    }
    g.spacing[a] = std::abs(step[0]);
  }
  if (!any) return false;
  g.origin = corner;
  if (!aligned) g.axes = axes;
  g.from = "MINC2 /minc-2.0/dimensions step/start/direction_cosines";
  apply_units(g, units, "mm", "MINC2 units");
  return true;
}

bool read_element_size(hid_t dataset, const std::string& dataset_path, Hdf5Geometry& g) {
  const auto v = attribute_numbers(dataset, "element_size_um");
  if (v.empty()) return false;
  const std::string field = dataset_path + " attribute element_size_um";
  if (v.size() != 3) {
    g.warnings.push_back(field + ": expected 3 values (z, y, x), found " + std::to_string(v.size()));
    return false;
  }
  g.spacing = {v[2], v[1], v[0]};
  g.units = "um";
  g.from = field;
  return true;
}

// One NXdata axis: voxel centres (n values) or bin edges (n + 1) -> step and voxel 0's corner.
bool nx_axis(hid_t group, const std::string& name, hsize_t n, double& step, double& corner,
             std::vector<std::string>& warnings) {
  bool edges = false;
  std::vector<double> c = coordinates(group, name, n);
  if (c.empty()) c = coordinates(group, name, n + 1), edges = true;
  if (c.empty()) {
    warnings.push_back("NXdata axis '" + name + "': no 1D dataset of " + std::to_string(n) + " centres or " +
                       std::to_string(n + 1) + " edges");
    return false;
  }
  const size_t steps = edges ? n : n - 1;
  step = steps ? (c.back() - c.front()) / double(steps) : 1.0;
  double worst = 0;
  for (size_t i = 0; i + 1 < c.size(); ++i) worst = std::max(worst, std::abs(c[i + 1] - c[i] - step));
  if (!std::isfinite(step) || step == 0) {
    warnings.push_back("NXdata axis '" + name + "': not increasing or decreasing");
    return false;
  }
  if (worst > 1e-6 * std::abs(step))
    warnings.push_back("NXdata axis '" + name + "' is not uniform (off by up to " + std::to_string(worst) +
                       "); using its mean step");
  corner = edges ? c.front() : c.front() - 0.5 * step;
  return true;
}

// NeXus NXdata: the dataset's group has NX_class "NXdata" and an `axes` attribute naming one
// coordinate dataset per dimension, slowest first ("." for none; the older "z:y:x" string too).
bool read_nxdata(hid_t file, hid_t dataset, const std::string& dataset_path, Hdf5Geometry& g) {
  const size_t slash = dataset_path.rfind('/');
  const std::string gpath = slash == 0 ? "/" : dataset_path.substr(0, slash);
  H5Id grp(H5Gopen2(file, gpath.c_str(), H5P_DEFAULT), H5Gclose);
  const auto cls = grp.valid() ? attribute_string(grp.get(), "NX_class") : std::nullopt;
  if (!cls || *cls != "NXdata") return false;
  std::vector<std::string> names = attribute_strings(grp.get(), "axes");
  if (names.size() == 1 && names[0].find(':') != std::string::npos) {
    const std::string all = names[0];
    names.clear();
    size_t b = 0;
    for (size_t e; (e = all.find(':', b)) != std::string::npos; b = e + 1) names.push_back(all.substr(b, e - b));
    names.push_back(all.substr(b));
  }
  H5Id space(H5Dget_space(dataset), H5Sclose);
  const int rank = H5Sget_simple_extent_ndims(space.get());
  hsize_t dims[4] = {};
  if (rank < 3 || rank > 4 || names.size() != size_t(rank)) return false;
  H5Sget_simple_extent_dims(space.get(), dims, nullptr);
  bool any = false, flipped = false;
  std::optional<std::string> units;
  std::array<double, 9> axes{};
  for (int a = 0; a < 3; ++a) {
    const std::string& name = names[size_t(rank - 1 - a)];
    double step = 1, corner = 0;
    if (name != "." && nx_axis(grp.get(), name, dims[rank - 1 - a], step, corner, g.warnings)) {
      any = true;
      g.spacing[a] = std::abs(step), g.origin[a] = corner;
      flipped = flipped || step < 0;
      H5Id d(H5Dopen2(grp.get(), name.c_str(), H5P_DEFAULT), H5Dclose);
      if (!units && d.valid()) units = attribute_string(d.get(), "units");
    }
    axes[a * 4] = step < 0 ? -g.spacing[a] : g.spacing[a];
  }
  if (!any) return false;
  if (flipped) g.axes = axes;
  g.from = "NeXus NXdata " + gpath + " axes";
  apply_units(g, units, "", "NXdata axis units");
  return true;
}

bool read_dxchange(hid_t file, Hdf5Geometry& g) {
  const std::string det = "/measurement/instrument/detector/";
  const std::string sys = "/measurement/instrument/detection_system/objective/";
  std::optional<Found> x, y;
  std::string from;
  double divide = 1;
  if ((x = dataset_numbers(file, sys + "resolution"))) {
    from = sys + "resolution";
  } else if ((x = dataset_numbers(file, det + "actual_pixel_size_x"))) {
    from = det + "actual_pixel_size_x";
    y = dataset_numbers(file, det + "actual_pixel_size_y");
  } else if ((x = dataset_numbers(file, det + "pixel_size_x"))) {
    from = det + "pixel_size_x";
    y = dataset_numbers(file, det + "pixel_size_y");
    if (auto m = dataset_numbers(file, sys + "magnification"); m && m->values[0] > 0) {
      divide = m->values[0];
      from += " / magnification";
    }
  } else {
    return false;
  }
  g.spacing[0] = x->values[0] / divide;
  g.spacing[1] = (y ? y->values[0] : x->values[0]) / divide;
  g.spacing[2] = g.spacing[0];
  g.from = "DXchange " + from;
  apply_units(g, x->units, "um", "DXchange " + from + " units");
  return true;
}

}  // namespace

Hdf5Geometry read_hdf5_geometry(hid_t file, hid_t dataset, const std::string& dataset_path) {
  Hdf5Geometry g;
  const bool minc = dataset_path.rfind("/minc-2.0/", 0) == 0;
  if (!(minc && read_minc2(file, g)) && !read_element_size(dataset, dataset_path, g) &&
      !read_nxdata(file, dataset, dataset_path, g))
    read_dxchange(file, g);
  H5Eclear2(H5E_DEFAULT);
  return g;
}

}  // namespace sokudo
