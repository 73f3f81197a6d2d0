#include "tools/bdv_xml.h"

#include <cstdio>
#include <fstream>
#include <sstream>

#include "formats/archive/atomic_file.h"

namespace sokudo {

namespace {

std::string num(double v) {
  char b[32];
  std::snprintf(b, sizeof b, "%.17g", v);
  return b;
}

// Level 0's voxel (i, j, k) centre -> world: rows of the 3x4 affine BigDataViewer expects.
std::string affine_text(const OmeMultiscale& m) {
  const auto& d = m.datasets.at(0);
  const size_t o = d.scale.size() - 3;  // skip t
  std::string s;
  for (int row = 0; row < 3; ++row) {  // x, y, z rows; OME lists z, y, x
    const size_t a = o + size_t(2 - row);
    for (int col = 0; col < 3; ++col) s += (col == row ? num(d.scale[a]) : "0") + " ";
    s += num(d.translation[a]) + (row < 2 ? " " : "");
  }
  return s;
}

std::string xml_escaped(const std::string& s) {
  std::string out;
  for (char c : s) {
    if (c == '&')
      out += "&amp;";
    else if (c == '<')
      out += "&lt;";
    else if (c == '>')
      out += "&gt;";
    else if (c == '"')
      out += "&quot;";
    else
      out += c;
  }
  return out;
}

std::string sidecar_text(const VolumeView& v, const ZarrExportPlan& plan, const std::string& zarr_name) {
  const auto& p = v.params();
  const std::string unit = plan.multiscale.axes.back().unit.empty() ? "pixel" : plan.multiscale.axes.back().unit;
  std::ostringstream x;
  x << "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<SpimData version=\"0.2\">\n"
    << "  <BasePath type=\"relative\">.</BasePath>\n  <SequenceDescription>\n"
    << "    <ImageLoader format=\"bdv.ome.zarr\" version=\"0.2\">\n"
    << "      <zarr type=\"relative\">" << xml_escaped(zarr_name) << "</zarr>\n    </ImageLoader>\n"
    << "    <ViewSetups>\n      <ViewSetup>\n        <id>0</id>\n        <name>" << xml_escaped(plan.multiscale.name)
    << "</name>\n        <size>" << p.dims[0] << " " << p.dims[1] << " " << p.dims[2] << "</size>\n"
    << "        <voxelSize>\n          <unit>" << unit << "</unit>\n          <size>" << num(p.spacing[0]) << " "
    << num(p.spacing[1]) << " " << num(p.spacing[2]) << "</size>\n        </voxelSize>\n"
    << "        <attributes>\n          <channel>0</channel>\n        </attributes>\n      </ViewSetup>\n"
    << "      <Attributes name=\"channel\">\n        <Channel>\n          <id>0</id>\n          <name>0</name>\n"
    << "        </Channel>\n      </Attributes>\n    </ViewSetups>\n"
    << "    <Timepoints type=\"range\">\n      <first>0</first>\n      <last>" << p.timesteps - 1
    << "</last>\n    </Timepoints>\n  </SequenceDescription>\n  <ViewRegistrations>\n";
  for (uint32_t t = 0; t < p.timesteps; ++t)
    x << "    <ViewRegistration timepoint=\"" << t << "\" setup=\"0\">\n      <ViewTransform type=\"affine\">\n"
      << "        <affine>" << affine_text(plan.multiscale) << "</affine>\n      </ViewTransform>\n"
      << "    </ViewRegistration>\n";
  x << "  </ViewRegistrations>\n</SpimData>\n";
  return x.str();
}

std::string base_name(std::string p) {
  while (p.size() > 1 && p.back() == '/') p.pop_back();
  const size_t slash = p.rfind('/');
  return slash == std::string::npos ? p : p.substr(slash + 1);
}

}  // namespace

std::string bdv_sidecar_path(const std::string& export_path) {
  std::string p = export_path;
  while (p.size() > 1 && p.back() == '/') p.pop_back();
  for (const char* ext : {".ome.zarr", ".zarr"})
    if (p.ends_with(ext) && p.size() > std::string(ext).size())
      return p.substr(0, p.size() - std::string(ext).size()) + ".xml";
  return p + ".xml";
}

Result<std::unique_ptr<TemporaryFile>> prepare_bdv_sidecar(const VolumeView& v, const ZarrExportPlan& plan,
                                                           const std::string& export_path, int zarr_format,
                                                           std::vector<std::string>& notes) {
  if (zarr_format != 2) {
    notes.push_back(
        "no BigDataViewer XML: its OME-Zarr loaders read Zarr v2 (OME-NGFF 0.4); export with --zarr 2 "
        "for BigDataViewer, MoBIE and BigStitcher");
    return std::unique_ptr<TemporaryFile>();
  }
  const std::string path = bdv_sidecar_path(export_path);
  auto tmp = std::make_unique<TemporaryFile>(temporary_name_for(path));
  std::ofstream f(tmp->path());
  f << sidecar_text(v, plan, base_name(export_path));
  f.close();
  if (!f.good()) return error(ErrorCode::kIo, path + ": cannot write the BigDataViewer sidecar (nothing published)");
  return tmp;
}

}  // namespace sokudo
