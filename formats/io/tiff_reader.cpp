// TIFF volume reader: a stack of single-slice files (a directory, a glob pattern or an explicit
// list, one z-slice per file) or one multi-page TIFF (one z-slice per page).
//
// Slices are greyscale (one sample per pixel) 8/16/32/64-bit integers or 32/64-bit floats, in
// strips or tiles, with any compression libtiff decodes; libtiff delivers host byte order. The
// stored sample values are delivered as they are: MinIsWhite is not inverted and a palette image
// gives its indices. Every slice must match the first in width, height and type. All slice
// headers are checked when the volume opens, so a bad slice fails before any output exists; a
// stack keeps at most one file open.
//
// Sources: TIFF 6.0 specification (Adobe, 1992), libtiff 4.5 manual pages (TIFFOpenExt,
// TIFFReadEncodedStrip, TIFFReadEncodedTile, TIFFSetSubDirectory).
#include <glob.h>
#include <sys/stat.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>
#include <tiffio.h>

#include <algorithm>
#include <cerrno>
#include <cstdarg>
#include <cstring>
#include <dirent.h>
#include <mutex>

#include "formats/io/tiff_geometry.h"
#include "formats/io/volume_readers_builtin.h"

namespace sokudo {

namespace {

// libtiff's messages for one open file, collected instead of printed to stderr.
struct TiffMessages {
  std::string path;  // libtiff names the file as the "module" of open errors: not repeated
  std::string errors, warnings;
  std::string text() const {
    if (!errors.empty()) return errors;
    return warnings.empty() ? "libtiff gave no reason" : warnings;
  }
};

int collect(const TiffMessages& m, std::string& into, const char* module, const char* fmt, va_list ap) {
  char buf[512];
  std::vsnprintf(buf, sizeof buf, fmt, ap);
  if (!into.empty()) into += "; ";
  if (module && *module && m.path != module) into += std::string(module) + ": ";
  into += buf;
  return 1;  // handled: libtiff skips its global (stderr) handler
}

int on_error(TIFF*, void* user, const char* module, const char* fmt, va_list ap) {
  auto* m = static_cast<TiffMessages*>(user);
  return collect(*m, m->errors, module, fmt, ap);
}

int on_warning(TIFF*, void* user, const char* module, const char* fmt, va_list ap) {
  auto* m = static_cast<TiffMessages*>(user);
  return collect(*m, m->warnings, module, fmt, ap);
}

struct TiffCloser {
  void operator()(TIFF* t) const { TIFFClose(t); }
};
using TiffPtr = std::unique_ptr<TIFF, TiffCloser>;

// Opens `path` for reading with messages going to `m` (which must outlive the handle).
TiffPtr open_tiff(const std::string& path, TiffMessages* m) {
  static std::once_flag once;
  std::call_once(once, [] {  // anything not routed through a per-file handler stays quiet too
    TIFFSetErrorHandler(nullptr);
    TIFFSetWarningHandler(nullptr);
  });
  m->path = path;
  TIFFOpenOptions* opts = TIFFOpenOptionsAlloc();
  TIFFOpenOptionsSetErrorHandlerExtR(opts, on_error, m);
  TIFFOpenOptionsSetWarningHandlerExtR(opts, on_warning, m);
  TiffPtr t(TIFFOpenExt(path.c_str(), "r", opts));
  TIFFOpenOptionsFree(opts);
  return t;
}

// The shape and type of one slice; slices of a volume must all be equal in these.
struct SliceFormat {
  uint32_t width = 0, height = 0;
  DType dtype = DType::kU8;
  bool operator==(const SliceFormat& o) const { return width == o.width && height == o.height && dtype == o.dtype; }
  std::string str() const { return std::to_string(width) + "x" + std::to_string(height) + " " + dtype_name(dtype); }
};

// Reads the format of the current directory; `where` names the file (and page) in errors.
Result<SliceFormat> read_format(TIFF* tif, const std::string& where) {
  SliceFormat f;
  uint16_t bits = 1, spp = 1, sfmt = SAMPLEFORMAT_UINT;
  if (!TIFFGetField(tif, TIFFTAG_IMAGEWIDTH, &f.width) || !TIFFGetField(tif, TIFFTAG_IMAGELENGTH, &f.height)) {
    return error(ErrorCode::kFormat, where + ": no ImageWidth/ImageLength tags");
  }
  if (f.width == 0 || f.height == 0)
    return error(ErrorCode::kFormat, where + ": the image is empty (width or height 0)");
  TIFFGetFieldDefaulted(tif, TIFFTAG_BITSPERSAMPLE, &bits);
  TIFFGetFieldDefaulted(tif, TIFFTAG_SAMPLESPERPIXEL, &spp);
  TIFFGetFieldDefaulted(tif, TIFFTAG_SAMPLEFORMAT, &sfmt);
  if (spp != 1) {
    return error(ErrorCode::kUnsupported,
                 where + ": has " + std::to_string(spp) +
                     " samples per pixel (RGB or with alpha); only single-channel greyscale slices are volumes");
  }
  const bool integer = sfmt == SAMPLEFORMAT_UINT || sfmt == SAMPLEFORMAT_INT || sfmt == SAMPLEFORMAT_VOID;
  const bool sign = sfmt == SAMPLEFORMAT_INT;
  if (integer && bits == 8)
    f.dtype = sign ? DType::kI8 : DType::kU8;
  else if (integer && bits == 16)
    f.dtype = sign ? DType::kI16 : DType::kU16;
  else if (integer && bits == 32)
    f.dtype = sign ? DType::kI32 : DType::kU32;
  else if (integer && bits == 64)
    f.dtype = sign ? DType::kI64 : DType::kU64;
  else if (sfmt == SAMPLEFORMAT_IEEEFP && bits == 32)
    f.dtype = DType::kF32;
  else if (sfmt == SAMPLEFORMAT_IEEEFP && bits == 64)
    f.dtype = DType::kF64;
  else {
    const char* kind = sfmt == SAMPLEFORMAT_IEEEFP ? "float" : integer ? "integer" : "complex or unknown-format";
    return error(ErrorCode::kUnsupported, where + ": " + std::to_string(bits) + "-bit " + kind +
                                              " samples are not supported (8/16/32/64-bit integers, 32/64-bit floats)");
  }
  return f;
}

bool natural_less(const std::string& a, const std::string& b) {
  auto digit = [](char c) { return c >= '0' && c <= '9'; };
  size_t i = 0, j = 0;
  while (i < a.size() && j < b.size()) {
    if (digit(a[i]) && digit(b[j])) {
      size_t ie = i, je = j;
      while (ie < a.size() && digit(a[ie])) ++ie;
      while (je < b.size() && digit(b[je])) ++je;
      size_t is = i, js = j;  // numbers compare by value: skip leading zeros, then length, then digits
      while (is + 1 < ie && a[is] == '0') ++is;
      while (js + 1 < je && b[js] == '0') ++js;
      if (ie - is != je - js) return ie - is < je - js;
      const int c = a.compare(is, ie - is, b, js, je - js);
      if (c != 0) return c < 0;
      i = ie;
      j = je;
    } else {
      if (a[i] != b[j]) return a[i] < b[j];
      ++i;
      ++j;
    }
  }
  if (i < a.size() || j < b.size()) return a.size() - i < b.size() - j;
  return a < b;  // equal up to leading zeros: any fixed order
}

bool tiff_name(const std::string& name) {
  std::string l = name;
  std::transform(l.begin(), l.end(), l.begin(), [](unsigned char c) { return char(std::tolower(c)); });
  return l.ends_with(".tif") || l.ends_with(".tiff");
}

bool exists(const std::string& path) {
  struct stat st {};
  return stat(path.c_str(), &st) == 0;
}

// The slice files of a directory, a glob pattern or an explicit list.
Result<std::vector<std::string>> expand_inputs(const PathList& paths) {
  if (paths.size() > 1) return paths;  // an explicit list: the stack in the given order
  const std::string& p = paths[0];
  std::vector<std::string> files;
  if (is_directory(p)) {
    DIR* d = opendir(p.c_str());
    if (!d) return error(ErrorCode::kIo, p + ": cannot list the directory: " + std::strerror(errno));
    while (const dirent* e = readdir(d)) {
      const std::string name = e->d_name;
      if (name[0] != '.' && tiff_name(name) && !is_directory(p + "/" + name)) files.push_back(p + "/" + name);
    }
    closedir(d);
    if (files.empty()) return error(ErrorCode::kNotFound, p + ": the directory holds no .tif or .tiff files");
  } else if (p.find_first_of("*?[") != std::string::npos && !exists(p)) {
    glob_t g{};
    const int rc = glob(p.c_str(), 0, nullptr, &g);
    if (rc == 0) {
      for (size_t i = 0; i < g.gl_pathc; ++i) {
        if (!is_directory(g.gl_pathv[i])) files.push_back(g.gl_pathv[i]);
      }
    }
    globfree(&g);
    if (rc == GLOB_NOMATCH || (rc == 0 && files.empty()))
      return error(ErrorCode::kNotFound, p + ": no files match the pattern");
    if (rc != 0)
      return error(ErrorCode::kIo, p + ": cannot expand the pattern (glob error " + std::to_string(rc) + ")");
  } else {
    return paths;
  }
  // Natural order, so slice_2 comes before slice_10.
  std::sort(files.begin(), files.end(), natural_less);
  return files;
}

// A compressed strip larger than this is not buffered whole for a band (read_strips).
constexpr uint64_t kStripBufferBytes = 16u << 20;

class TiffReader final : public VolumeReader {
 public:
  const VolumeInfo& info() const override { return info_; }
  const char* format_name() const override { return "tiff"; }
  uint64_t bytes_read() const override { return bytes_read_; }

  Status read_slab(uint32_t t, uint64_t z0, uint64_t nz, void* dst) override {
    return read_band(t, z0, nz, 0, info_.dims[1], dst);
  }

  // Bands: only the strips or tiles that meet the band's rows are decoded (rows of uncompressed
  // strips and of huge compressed ones one at a time), so memory follows the band, not the slice.
  // A compressed strip or tile taller than a band is decoded again for each band it meets.
  bool reads_bands() const override { return true; }
  Status read_band(uint32_t t, uint64_t z0, uint64_t nz, uint64_t y0, uint64_t ny, void* dst) override {
    assert(t == 0 && z0 + nz <= info_.dims[2] && y0 + ny <= info_.dims[1]);
    (void)t;
    const uint64_t band = info_.dims[0] * ny * dtype_size(info_.dtype);
    auto* out = static_cast<unsigned char*>(dst);
    // Slices are decoded in parallel, each with its own libtiff handle: a stack's slice is its own
    // file; a multi-page file is open once per thread, each handle seeking to its page. The error
    // reported is the first slice's that failed, whatever the thread count.
    std::vector<Status> status(static_cast<size_t>(nz));
    tbb::parallel_for(uint64_t(0), nz,
                      [&](uint64_t i) { status[size_t(i)] = read_slice(z0 + i, out + i * band, y0, ny); });
    for (const Status& s : status) SOKUDO_TRY(s);
    bytes_read_ += nz * band;
    return Status::ok();
  }

  // "FILE" for a stack, "FILE page N" for a multi-page file.
  std::string where(uint64_t z) const { return multipage_ ? files_[0] + " page " + std::to_string(z) : files_[z]; }

  // Rows [y0, y0 + ny) of slice z into dst (ny rows of the slice's width).
  Status read_slice(uint64_t z, unsigned char* dst, uint64_t y0, uint64_t ny) {
    TIFF* tif = nullptr;
    TiffPtr slice_file;
    TiffMessages slice_msgs;
    PageHandle* page = multipage_ ? &pages_open_.local() : nullptr;
    if (page && !page->tif) {
      page->msgs = std::make_unique<TiffMessages>();
      page->tif = open_tiff(files_[0], page->msgs.get());
      if (!page->tif) return error(ErrorCode::kFormat, files_[0] + ": cannot reopen: " + page->msgs->text());
    }
    TiffMessages& msgs = page ? *page->msgs : slice_msgs;
    msgs.errors.clear();
    msgs.warnings.clear();
    if (page) {
      if (!TIFFSetSubDirectory(page->tif.get(), pages_[z])) {
        return error(ErrorCode::kFormat, where(z) + ": cannot read its directory: " + msgs.text());
      }
      tif = page->tif.get();
    } else {
      slice_file = open_tiff(files_[z], &slice_msgs);
      if (!slice_file) {
        return error(exists(files_[z]) ? ErrorCode::kFormat : ErrorCode::kNotFound,
                     files_[z] + ": slice " + std::to_string(z) + " cannot be opened: " + slice_msgs.text());
      }
      tif = slice_file.get();
    }
    auto f = read_format(tif, where(z));
    if (!f) return f.status();
    if (!(*f == format_)) return mismatch(z, *f);
    return TIFFIsTiled(tif) ? read_tiles(tif, z, msgs, dst, y0, ny) : read_strips(tif, z, msgs, dst, y0, ny);
  }

  Status read_tiles(TIFF* tif, uint64_t z, const TiffMessages& msgs, unsigned char* dst, uint64_t y0, uint64_t ny) {
    const size_t es = dtype_size(format_.dtype);
    const uint64_t w = format_.width, h = format_.height;
    uint32_t tw = 0, th = 0;
    TIFFGetField(tif, TIFFTAG_TILEWIDTH, &tw);
    TIFFGetField(tif, TIFFTAG_TILELENGTH, &th);
    const uint64_t tile_bytes = uint64_t(tw) * th * es;
    if (tw == 0 || th == 0 || TIFFTileSize64(tif) != tile_bytes) {
      return error(ErrorCode::kFormat, where(z) + ": bad tile size " + std::to_string(tw) + "x" + std::to_string(th));
    }
    // Tiles are multiples of 16 and need not exceed the image by more than that: a larger one
    // holds nothing but padding, and its buffer would be sized by the header alone.
    auto padded = [](uint64_t n) { return std::max<uint64_t>(16, (n + 15) / 16 * 16); };
    if (tw > padded(w) || th > padded(h)) {
      return error(ErrorCode::kFormat, where(z) + ": tile size " + std::to_string(tw) + "x" + std::to_string(th) +
                                           " is larger than the " + std::to_string(w) + "x" + std::to_string(h) +
                                           " image it tiles");
    }
    std::vector<unsigned char> tile_buf(static_cast<size_t>(tile_bytes));  // per call: slices decode in parallel
    for (uint64_t ty = y0 / th * th; ty < y0 + ny; ty += th) {
      for (uint32_t tx = 0; tx < w; tx += tw) {
        const uint32_t tile = TIFFComputeTile(tif, tx, uint32_t(ty), 0, 0);
        if (TIFFReadEncodedTile(tif, tile, tile_buf.data(), tmsize_t(tile_bytes)) < 0) {
          return error(ErrorCode::kFormat, where(z) + ": tile at x " + std::to_string(tx) + ", y " +
                                               std::to_string(ty) + " cannot be decoded: " + msgs.text());
        }
        const uint64_t cols = std::min<uint64_t>(tw, w - tx);
        const uint64_t r0 = std::max(ty, y0), r1 = std::min({ty + th, h, y0 + ny});
        for (uint64_t r = r0; r < r1; ++r) {
          std::memcpy(dst + ((r - y0) * w + tx) * es, tile_buf.data() + (r - ty) * tw * es, size_t(cols * es));
        }
      }
    }
    return Status::ok();
  }

  Status read_strips(TIFF* tif, uint64_t z, const TiffMessages& msgs, unsigned char* dst, uint64_t y0, uint64_t ny) {
    const size_t es = dtype_size(format_.dtype);
    const uint64_t w = format_.width, h = format_.height;
    uint32_t rps = 0;
    TIFFGetFieldDefaulted(tif, TIFFTAG_ROWSPERSTRIP, &rps);
    if (rps == 0 || rps > h) rps = uint32_t(h);
    if (TIFFScanlineSize64(tif) != w * es) {
      return error(ErrorCode::kFormat,
                   where(z) + ": unexpected scanline size " + std::to_string(TIFFScanlineSize64(tif)));
    }
    uint16_t compression = COMPRESSION_NONE;
    TIFFGetFieldDefaulted(tif, TIFFTAG_COMPRESSION, &compression);
    // A band of an uncompressed file is read row by row (random access: only the band). So is a
    // band meeting compressed strips too large to buffer one per slice read in parallel: libtiff
    // decodes each strip from its start up to the band's last row, with one row of memory.
    const bool whole = y0 == 0 && ny == h;
    const bool huge_strips = uint64_t(rps) * w * es > kStripBufferBytes;
    if (!whole && (compression == COMPRESSION_NONE || huge_strips)) {
      // Compressed rows decode in order from their strip's first row (reading an earlier row
      // restarts the strip); the rows before the band go through one scanline of scratch.
      std::vector<unsigned char> skip(compression == COMPRESSION_NONE ? 0 : size_t(w * es));
      const uint64_t from = compression == COMPRESSION_NONE ? y0 : y0 / rps * rps;
      for (uint64_t r = from; r < y0 + ny; ++r) {
        unsigned char* into = r < y0 ? skip.data() : dst + (r - y0) * w * es;
        if (TIFFReadScanline(tif, into, uint32_t(r), 0) < 0) {
          return error(ErrorCode::kFormat, where(z) + ": row " + std::to_string(r) + " cannot be read: " + msgs.text());
        }
      }
      return Status::ok();
    }
    std::vector<unsigned char> strip_buf;  // a strip that holds rows outside the band
    const uint32_t strips = TIFFNumberOfStrips(tif);
    for (uint64_t row = y0 / rps * rps, s = y0 / rps; row < y0 + ny; row += rps, ++s) {
      const uint64_t rows = std::min<uint64_t>(rps, h - row), bytes = rows * w * es;
      const bool inside = row >= y0 && row + rows <= y0 + ny;
      if (!inside) strip_buf.resize(size_t(bytes));
      unsigned char* into = inside ? dst + (row - y0) * w * es : strip_buf.data();
      if (s >= strips || TIFFReadEncodedStrip(tif, uint32_t(s), into, tmsize_t(bytes)) != tmsize_t(bytes)) {
        return error(ErrorCode::kFormat,
                     where(z) + ": strip " + std::to_string(s) + " (rows from " + std::to_string(row) +
                         ") cannot be decoded: " + (s >= strips ? "the file has too few strips" : msgs.text()));
      }
      if (inside) continue;
      const uint64_t r0 = std::max(row, y0), r1 = std::min(row + rows, y0 + ny);
      std::memcpy(dst + (r0 - y0) * w * es, strip_buf.data() + (r0 - row) * w * es, size_t((r1 - r0) * w * es));
    }
    return Status::ok();
  }

  Status mismatch(uint64_t z, const SliceFormat& f) const {
    std::string what;
    if (f.width != format_.width || f.height != format_.height)
      what = "size " + std::to_string(f.width) + "x" + std::to_string(f.height);
    if (f.dtype != format_.dtype) what += std::string(what.empty() ? "" : " and ") + "type " + dtype_name(f.dtype);
    return error(ErrorCode::kFormat, where(z) + ": slice " + std::to_string(z) + " has " + what +
                                         " but the first slice (" + where(0) + ") is " + format_.str() +
                                         "; all slices must match");
  }

  std::vector<std::string> files_;
  bool multipage_ = false;  // one file, one slice per page (a single-page file is depth 1)
  struct PageHandle {       // a thread's handle on the multi-page file; its messages at a fixed address
    std::unique_ptr<TiffMessages> msgs;
    TiffPtr tif;
  };
  tbb::enumerable_thread_specific<PageHandle> pages_open_;  // opened on a thread's first page
  std::vector<uint64_t> pages_;                             // directory offsets of the pages
  SliceFormat format_;
  VolumeInfo info_;
  uint64_t bytes_read_ = 0;
};

std::string compression_name(TIFF* tif) {
  uint16_t c = COMPRESSION_NONE;
  TIFFGetFieldDefaulted(tif, TIFFTAG_COMPRESSION, &c);
  if (c == COMPRESSION_NONE) return "uncompressed";
  const TIFFCodec* codec = TIFFFindCODEC(c);
  return codec && codec->name ? std::string(codec->name) : "compression " + std::to_string(c);
}

}  // namespace

bool probe_tiff(const unsigned char* head, size_t n) {
  if (n < 4) return false;
  // Classic TIFF (42) and BigTIFF (43), either byte order.
  return (head[0] == 'I' && head[1] == 'I' && (head[2] == 42 || head[2] == 43) && head[3] == 0) ||
         (head[0] == 'M' && head[1] == 'M' && head[2] == 0 && (head[3] == 42 || head[3] == 43));
}

Result<std::unique_ptr<VolumeReader>> open_tiff_volume(const PathList& paths, const ReaderOptions&) {
  if (paths.empty()) return error(ErrorCode::kInvalidArgument, "no TIFF input given");
  auto files = expand_inputs(paths);
  if (!files) return files.status();
  auto r = std::make_unique<TiffReader>();
  r->files_ = std::move(*files);
  const auto& fl = r->files_;
  for (size_t z = 0; z < fl.size(); ++z) {
    if (!exists(fl[z])) {
      return error(ErrorCode::kNotFound,
                   fl[z] + ": slice " + std::to_string(z) + " of the stack is missing (" + std::strerror(errno) + ")");
    }
  }

  TiffMessages first_msgs;
  TiffPtr first = open_tiff(fl[0], &first_msgs);
  if (!first) return error(ErrorCode::kFormat, fl[0] + ": not a readable TIFF: " + first_msgs.text());
  auto f = read_format(first.get(), fl[0]);
  if (!f) return f.status();
  r->format_ = *f;
  TiffGeometry geo = read_tiff_geometry(first.get());
  r->info_.spacing = geo.spacing;
  r->info_.units = geo.units;
  r->info_.geometry_from = geo.from;
  for (const std::string& w : geo.warnings) r->info_.warnings.push_back(fl[0] + ": " + w);
  const std::string compression = compression_name(first.get());
  const bool tiled = TIFFIsTiled(first.get());

  r->multipage_ = fl.size() == 1;
  if (r->multipage_) {
    // One file: every page is a z-slice. Walk the directories once, checking each page and
    // keeping its offset so a slice can be read without walking the chain again.
    r->pages_.push_back(TIFFCurrentDirOffset(first.get()));
    while (TIFFReadDirectory(first.get())) {
      const uint64_t z = r->pages_.size();
      r->pages_.push_back(TIFFCurrentDirOffset(first.get()));
      auto pf = read_format(first.get(), fl[0] + " page " + std::to_string(z));
      if (!pf) return pf.status();
      if (!(*pf == r->format_)) return r->mismatch(z, *pf);
    }
    if (!first_msgs.errors.empty()) {
      return error(ErrorCode::kFormat,
                   fl[0] + ": page " + std::to_string(r->pages_.size()) + " cannot be read: " + first_msgs.errors);
    }
    first.reset();  // each reading thread opens its own handle (read_slice)
  } else {
    first.reset();
    for (size_t z = 1; z < fl.size(); ++z) {
      TiffMessages m;
      TiffPtr t = open_tiff(fl[z], &m);
      if (!t)
        return error(ErrorCode::kFormat,
                     fl[z] + ": slice " + std::to_string(z) + " is not a readable TIFF: " + m.text());
      auto sf = read_format(t.get(), fl[z]);
      if (!sf) return sf.status();
      if (!(*sf == r->format_)) return r->mismatch(z, *sf);
    }
  }
  const uint64_t depth = r->multipage_ ? r->pages_.size() : fl.size();
  r->info_.dims = {r->format_.width, r->format_.height, depth};
  r->info_.dtype = r->format_.dtype;
  auto bytes = checked_volume_bytes(r->info_.dims, depth, dtype_size(r->format_.dtype), fl[0]);
  if (!bytes) return bytes.status();
  r->info_.description = std::string("TIFF ") +
                         (!r->multipage_ ? "stack of " + std::to_string(depth) + " files"
                          : depth > 1    ? "multi-page file, " + std::to_string(depth) + " pages"
                                         : "single image") +
                         ", " + r->format_.str() + ", " + compression + (tiled ? ", tiled" : "");
  return std::unique_ptr<VolumeReader>(std::move(r));
}

}  // namespace sokudo
