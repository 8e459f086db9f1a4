// Two-buffer run-length encoded images (the paper's RLE).
//
// An encoded image covers a PixelRange `extent` of a full image of `size`.
// It has two buffers:
//   - the index: counts of alternately empty and nonempty pixels, in scanline
//     order across the extent, starting with an empty count;
//   - the pixels: only the nonempty pixels, in the same order.
//
// Canonical index: runs[0] is the leading empty count and may be 0; every
// later count is > 0; the counts add up to extent.size(); the odd-numbered
// counts add up to the number of pixels. A zero-length extent has no runs.
//
// Runs are counted in scanline order but do not stop at the end of a
// scanline: an empty stretch that covers the rest of one row and the start
// of the next is one count. At 32K ranks and 8K rows, per-row counts for the
// rows a rank does not touch would cost more index memory (1 GiB) than the
// pixels themselves; this way an index costs O(rows of its boxes), and
// pieces whose cuts fall inside a row need no special case.
//
// EncodedView is a non-owning view (index pointer + pixel pointer).
// EncodedImage owns both buffers; SubImage owns a new index only and points
// into a parent's pixels (a zero-copy piece).
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <string>
#include <type_traits>
#include <vector>

#include "radixk/buffer.hpp"
#include "radixk/pixel.hpp"
#include "radixk/raster.hpp"
#include "radixk/types.hpp"

namespace radixk {

using RunCount = std::uint32_t;

/// Whether kernels touch pixels.
enum class PayloadWork {
  pixels,     ///< blend and copy pixels (real payload)
  index_only  ///< merge indices and count, touch no pixel (modeled payload)
};

template <class F>
struct EncodedView {
  using Pixel = typename F::Pixel;
  ImageSize size;
  PixelRange extent;
  const RunCount* runs = nullptr;
  std::size_t nruns = 0;
  const Pixel* pixels = nullptr;
  std::uint64_t npixels = 0;

  std::size_t index_bytes() const { return nruns * sizeof(RunCount); }
  std::size_t pixel_bytes() const { return static_cast<std::size_t>(npixels) * sizeof(Pixel); }
  /// Index plus pixels (the compression ratio is raster bytes / this).
  std::size_t encoded_bytes() const { return index_bytes() + pixel_bytes(); }
  /// What the extent would cost unencoded.
  std::size_t raster_bytes() const { return static_cast<std::size_t>(extent.size()) * sizeof(Pixel); }
};

/// Appends runs in canonical form, merging neighbours of the same kind.
class RunWriter {
 public:
  explicit RunWriter(std::vector<RunCount>& runs) : runs_(runs) { runs_.clear(); }
  void empty(std::uint64_t n) {
    if (n == 0) return;
    if (runs_.empty()) {
      runs_.push_back(static_cast<RunCount>(n));
    } else if (runs_.size() % 2 == 1) {
      runs_.back() += static_cast<RunCount>(n);
    } else {
      runs_.push_back(static_cast<RunCount>(n));
    }
  }
  void full(std::uint64_t n) {
    if (n == 0) return;
    if (runs_.empty()) {
      runs_.push_back(0);
      runs_.push_back(static_cast<RunCount>(n));
    } else if (runs_.size() % 2 == 0) {
      runs_.back() += static_cast<RunCount>(n);
    } else {
      runs_.push_back(static_cast<RunCount>(n));
    }
  }

 private:
  std::vector<RunCount>& runs_;
};

/// Checks an index against its extent and pixel count; throws Error naming
/// the first problem. O(nruns). Used on every received buffer.
void validate_index(const RunCount* runs, std::size_t nruns, std::uint64_t extent_size, std::uint64_t npixels);

/// With PayloadWork::index_only a view may have pixels but no pixel buffer
/// (the simulator's modeled payload).
template <class F>
void validate(const EncodedView<F>& v, PayloadWork work) {
  validate(v.size);
  if (v.extent.begin > v.extent.end || v.extent.end > v.size.pixels())
    throw Error("encoded image: extent " + to_string(v.extent) + " is not inside the " + to_string(v.size) +
                " image");
  validate_index(v.runs, v.nruns, v.extent.size(), v.npixels);
  if (work == PayloadWork::pixels && v.npixels > 0 && v.pixels == nullptr)
    throw Error("encoded image: has pixels but no pixel buffer");
}

template <class F>
void validate(const EncodedView<F>& v) {
  validate(v, PayloadWork::pixels);
}

/// Owns an index and a pixel buffer. Reuse one across rounds and frames: its
/// buffers only grow.
template <class F>
class EncodedImage {
 public:
  using Format = F;
  using Pixel = typename F::Pixel;

  EncodedImage() = default;
  explicit EncodedImage(const PixelAllocator* alloc) : pixels_(alloc) {}

  EncodedView<F> view() const { return {size_, extent_, runs_.data(), runs_.size(), pixels_.data(), npixels_}; }
  operator EncodedView<F>() const { return view(); }

  const ImageSize& size() const { return size_; }
  const PixelRange& extent() const { return extent_; }
  const std::vector<RunCount>& runs() const { return runs_; }
  std::uint64_t npixels() const { return npixels_; }
  const Pixel* pixels() const { return pixels_.data(); }

  // ---- for producers (encoders, compositors, receivers) ----
  /// Starts a new image of `size` over `extent` with room for `max_pixels`.
  /// Returns the pixel buffer to fill; the runs vector to fill is runs_mut().
  Pixel* begin(const ImageSize& size, const PixelRange& extent, std::uint64_t max_pixels) {
    size_ = size;
    extent_ = extent;
    npixels_ = 0;
    runs_.clear();
    pixels_.reserve_discard(static_cast<std::size_t>(max_pixels));
    return pixels_.data();
  }
  std::vector<RunCount>& runs_mut() { return runs_; }
  Pixel* pixels_mut() { return pixels_.data(); }
  void finish(std::uint64_t npixels) { npixels_ = npixels; }
  std::size_t pixel_capacity() const { return pixels_.capacity(); }

  /// Frees the index's memory (the image is then empty). For images of the modeled payload,
  /// whose every rank may share one process: their buffers are only indices.
  void release_index() {
    std::vector<RunCount>().swap(runs_);
    npixels_ = 0;
  }

  /// Deep copy of a view (index, and pixels unless index_only).
  void assign(const EncodedView<F>& v, PayloadWork work = PayloadWork::pixels) {
    const bool px = work == PayloadWork::pixels;
    Pixel* out = begin(v.size, v.extent, px ? v.npixels : 0);
    runs_.assign(v.runs, v.runs + v.nruns);
    if (px && v.npixels) std::memcpy(out, v.pixels, static_cast<std::size_t>(v.npixels) * sizeof(Pixel));
    finish(v.npixels);
  }

 private:
  ImageSize size_;
  PixelRange extent_;
  std::vector<RunCount> runs_;
  PixelBuffer<Pixel> pixels_;
  std::uint64_t npixels_ = 0;
};

/// A piece of a parent image: a new index, and a pointer into the parent's
/// pixel buffer (no pixel is copied, no pixel memory allocated). Valid while
/// the parent's pixels are.
template <class F>
class SubImage {
 public:
  EncodedView<F> view() const { return {size_, extent_, runs_.data(), runs_.size(), pixels_, npixels_}; }
  operator EncodedView<F>() const { return view(); }
  const std::vector<RunCount>& runs() const { return runs_; }
  /// Frees the index (the view is then empty), as EncodedImage::release_index.
  void release_index() {
    std::vector<RunCount>().swap(runs_);
    npixels_ = 0;
  }

 private:
  template <class G>
  friend void split(const EncodedView<G>& parent, const PixelRange* pieces, std::size_t npieces, SubImage<G>* out);
  ImageSize size_;
  PixelRange extent_;
  std::vector<RunCount> runs_;
  const typename F::Pixel* pixels_ = nullptr;
  std::uint64_t npixels_ = 0;
};

/// Cuts `parent` into views of `pieces`, which must be ascending,
/// non-overlapping and inside the parent's extent (gaps are allowed). One
/// pass over the parent's index: O(nruns + npieces).
template <class F>
void split(const EncodedView<F>& parent, const PixelRange* pieces, std::size_t npieces, SubImage<F>* out) {
  std::uint64_t prev_end = parent.extent.begin;
  for (std::size_t i = 0; i < npieces; ++i) {
    const PixelRange& r = pieces[i];
    if (r.begin > r.end || r.begin < prev_end || r.end > parent.extent.end)
      throw Error("split: piece " + std::to_string(i) + " " + to_string(r) +
                  " is not ascending and inside the parent extent " + to_string(parent.extent));
    prev_end = r.end;
  }
  // Cursor over the parent's runs: run j covers [pos, pos + runs[j]).
  std::size_t j = 0;
  std::uint64_t pos = parent.extent.begin;  // start of run j
  std::uint64_t pix = 0;                    // pixels before run j
  for (std::size_t i = 0; i < npieces; ++i) {
    const PixelRange& r = pieces[i];
    SubImage<F>& s = out[i];
    s.size_ = parent.size;
    s.extent_ = r;
    RunWriter w(s.runs_);
    // Advance to the run containing r.begin.
    while (j < parent.nruns && pos + parent.runs[j] <= r.begin) {
      if (j % 2 == 1) pix += parent.runs[j];
      pos += parent.runs[j];
      ++j;
    }
    const std::uint64_t first_pix = pix + ((j % 2 == 1 && j < parent.nruns) ? (r.begin - pos) : 0);
    std::uint64_t cur = r.begin;
    std::size_t jj = j;
    std::uint64_t p = pos;
    while (cur < r.end && jj < parent.nruns) {
      const std::uint64_t run_end = p + parent.runs[jj];
      const std::uint64_t take = std::min(run_end, r.end) - cur;
      if (jj % 2 == 1)
        w.full(take);
      else
        w.empty(take);
      cur += take;
      if (cur == run_end) {
        p = run_end;
        ++jj;
      }
    }
    if (r.size() > 0 && s.runs_.empty()) s.runs_.push_back(0);  // cannot happen for a valid parent
    s.pixels_ = parent.pixels ? parent.pixels + first_pix : nullptr;
    std::uint64_t n = 0;
    for (std::size_t k = 1; k < s.runs_.size(); k += 2) n += s.runs_[k];
    s.npixels_ = n;
  }
}

/// One piece.
template <class F>
void take_view(const EncodedView<F>& parent, const PixelRange& piece, SubImage<F>& out) {
  split(parent, &piece, 1, &out);
}

// ---------------------------------------------------------------------------
// Encoding

/// Horizontal spans [x0, x1) of row y that the union of boxes covers, as a
/// list of row bands (consecutive rows sharing the same spans).
struct BoxBand {
  std::int64_t y0, y1;
  std::vector<std::pair<std::int64_t, std::int64_t>> spans;  // sorted, disjoint, non-adjacent
};
/// O(nboxes^2 log nboxes) at worst; never looks at pixels. Empty boxes are ignored.
std::vector<BoxBand> box_bands(const std::vector<Box>& boxes);
/// Pixels covered by the union of the boxes.
std::uint64_t union_area(const std::vector<Box>& boxes);
/// The union of the boxes as disjoint rectangles (one per band and span),
/// appended to `out`: what an image composited from those boxes covers.
void append_union_rectangles(const std::vector<Box>& boxes, std::vector<Box>& out);

struct EncodeOptions {
  /// Reject any pixel read (inside the boxes, empty or not) with a NaN or
  /// infinite colour or alpha, alpha outside [0, 1], negative colour, or a
  /// NaN depth (see pixel.hpp). On by default; costs a compare per channel.
  bool check_pixels = true;
};

namespace detail {
template <class F>
bool pixel_ok(const typename F::Pixel& p) {
  if constexpr (std::is_same<F, RGBA8>::value) {
    (void)p;
    return true;
  } else {
    const bool rgba_ok = std::isfinite(p.r) && std::isfinite(p.g) && std::isfinite(p.b) && std::isfinite(p.a) &&
                         p.a >= 0.0f && p.a <= 1.0f && p.r >= 0.0f && p.g >= 0.0f && p.b >= 0.0f;
    if constexpr (std::is_same<F, RGBAZ32F>::value) return rgba_ok && !std::isnan(p.z);
    return rgba_ok;
  }
}
[[noreturn]] void bad_pixel(const char* format, std::int64_t x, std::int64_t y, const std::string& value);
template <class F>
std::string pixel_string(const typename F::Pixel& p) {
  std::string s = "(" + std::to_string(+p.r) + ", " + std::to_string(+p.g) + ", " + std::to_string(+p.b) + ", " +
                  std::to_string(+p.a);
  if constexpr (std::is_same<F, RGBAZ32F>::value) s += ", z=" + std::to_string(p.z);
  return s + ")";
}
}  // namespace detail

/// Encodes the pixels that `source(y, x0, x1, out)` writes for each covered
/// span (out has room for x1 - x0 pixels) over the full image. Only spans
/// inside the boxes are requested; empty pixels inside them are compressed.
/// Time and memory are proportional to the boxes' area, not the image's.
template <class F, class Source>
void encode_spans(const ImageSize& size, const std::vector<Box>& boxes, Source&& source, EncodedImage<F>& out,
                  const EncodeOptions& opt = {}) {
  using Pixel = typename F::Pixel;
  validate(size);
  validate_boxes(boxes, size);
  const std::vector<BoxBand> bands = box_bands(boxes);
  std::uint64_t cap = 0;
  for (const BoxBand& b : bands)
    for (const auto& s : b.spans) cap += static_cast<std::uint64_t>(s.second - s.first) * static_cast<std::uint64_t>(b.y1 - b.y0);
  Pixel* px = out.begin(size, full_range(size), cap);
  RunWriter w(out.runs_mut());
  std::uint64_t cur = 0, n = 0;
  const std::uint64_t W = static_cast<std::uint64_t>(size.width);
  for (const BoxBand& band : bands) {
    for (std::int64_t y = band.y0; y < band.y1; ++y) {
      for (const auto& s : band.spans) {
        const std::uint64_t start = static_cast<std::uint64_t>(y) * W + static_cast<std::uint64_t>(s.first);
        w.empty(start - cur);
        const std::int64_t len = s.second - s.first;
        Pixel* dst = px + n;
        source(y, s.first, s.second, dst);
        // Compact in place: keep nonempty pixels, count runs.
        std::int64_t i = 0;
        Pixel* keep = dst;
        while (i < len) {
          std::int64_t j = i;
          while (j < len && F::empty(dst[j])) {
            if (opt.check_pixels && !detail::pixel_ok<F>(dst[j]))
              detail::bad_pixel(F::name, s.first + j, y, detail::pixel_string<F>(dst[j]));
            ++j;
          }
          w.empty(static_cast<std::uint64_t>(j - i));
          i = j;
          while (j < len && !F::empty(dst[j])) {
            if (opt.check_pixels && !detail::pixel_ok<F>(dst[j]))
              detail::bad_pixel(F::name, s.first + j, y, detail::pixel_string<F>(dst[j]));
            ++j;
          }
          if (j > i) {
            if (keep != dst + i) std::memmove(keep, dst + i, static_cast<std::size_t>(j - i) * sizeof(Pixel));
            keep += (j - i);
            w.full(static_cast<std::uint64_t>(j - i));
          }
          i = j;
        }
        n += static_cast<std::uint64_t>(keep - dst);
        cur = start + static_cast<std::uint64_t>(len);
      }
    }
  }
  w.empty(size.pixels() - cur);
  out.finish(n);
}

/// Encodes a raster, reading only pixels inside the boxes.
template <class F>
void encode(const Raster<F>& img, const std::vector<Box>& boxes, EncodedImage<F>& out, const EncodeOptions& opt = {}) {
  using Pixel = typename F::Pixel;
  encode_spans<F>(
      img.size(), boxes,
      [&img](std::int64_t y, std::int64_t x0, std::int64_t x1, Pixel* dst) {
        std::memcpy(dst, img.row(y) + x0, static_cast<std::size_t>(x1 - x0) * sizeof(Pixel));
      },
      out, opt);
}

/// Index from boxes alone, every covered pixel nonempty; no pixel memory is
/// touched or allocated (the simulator's modeled payload).
template <class F>
void encode_index_only(const ImageSize& size, const std::vector<Box>& boxes, EncodedImage<F>& out) {
  validate(size);
  validate_boxes(boxes, size);
  const std::vector<BoxBand> bands = box_bands(boxes);
  out.begin(size, full_range(size), 0);
  RunWriter w(out.runs_mut());
  std::uint64_t cur = 0, n = 0;
  const std::uint64_t W = static_cast<std::uint64_t>(size.width);
  for (const BoxBand& band : bands)
    for (std::int64_t y = band.y0; y < band.y1; ++y)
      for (const auto& s : band.spans) {
        const std::uint64_t start = static_cast<std::uint64_t>(y) * W + static_cast<std::uint64_t>(s.first);
        w.empty(start - cur);
        w.full(static_cast<std::uint64_t>(s.second - s.first));
        n += static_cast<std::uint64_t>(s.second - s.first);
        cur = start + static_cast<std::uint64_t>(s.second - s.first);
      }
  w.empty(size.pixels() - cur);
  out.finish(n);
}

/// Index from several spans per row (CSR), every covered pixel nonempty; no
/// pixel memory (the modeled payload of a union of projected hulls): row
/// y0 + i has the spans spans[row_start[i] .. row_start[i + 1]), each
/// [x0, x1) with 0 <= x0 < x1 <= width, ascending and disjoint (x0 >= the
/// previous span's x1; touching spans are joined into one run). row_start
/// has rows + 1 entries, ascending, the last one spans.size() (or is empty:
/// no rows). O(rows + spans).
template <class F>
void encode_index_only_spans(const ImageSize& size, std::int64_t y0, const std::vector<std::size_t>& row_start,
                             const std::vector<std::pair<std::int64_t, std::int64_t>>& spans, EncodedImage<F>& out) {
  validate(size);
  const std::int64_t rows = row_start.empty() ? 0 : static_cast<std::int64_t>(row_start.size()) - 1;
  if (row_start.empty() ? !spans.empty() : (row_start.front() != 0 || row_start.back() != spans.size()))
    throw Error("encode_index_only_spans: row_start must run from 0 to the " + std::to_string(spans.size()) +
                " spans");
  if (rows > 0 && (y0 < 0 || y0 + rows > size.height))
    throw Error("encode_index_only_spans: rows " + std::to_string(y0) + " .. " + std::to_string(y0 + rows) +
                " outside the " + to_string(size) + " image");
  out.begin(size, full_range(size), 0);
  RunWriter w(out.runs_mut());
  std::uint64_t cur = 0, n = 0;
  const std::uint64_t W = static_cast<std::uint64_t>(size.width);
  for (std::int64_t i = 0; i < rows; ++i) {
    const std::size_t b = row_start[static_cast<std::size_t>(i)], e = row_start[static_cast<std::size_t>(i) + 1];
    if (e < b) throw Error("encode_index_only_spans: row_start is not ascending at row " + std::to_string(y0 + i));
    std::int64_t prev = 0;
    for (std::size_t j = b; j < e; ++j) {
      const auto& s = spans[j];
      if (s.first < prev || s.second > size.width || s.first >= s.second)
        throw Error("encode_index_only_spans: span [" + std::to_string(s.first) + ", " + std::to_string(s.second) +
                    ") of row " + std::to_string(y0 + i) + " is empty, not inside [0, " +
                    std::to_string(size.width) + ") or not after the previous span (which ends at " +
                    std::to_string(prev) + ")");
      prev = s.second;
      const std::uint64_t start = static_cast<std::uint64_t>(y0 + i) * W + static_cast<std::uint64_t>(s.first);
      const std::uint64_t len = static_cast<std::uint64_t>(s.second - s.first);
      w.empty(start - cur);
      w.full(len);
      n += len;
      cur = start + len;
    }
  }
  w.empty(size.pixels() - cur);
  out.finish(n);
}

/// Joins pieces whose extents are adjacent and ascending (empty extents
/// are skipped) into one image over their union. Pixels are copied (not
/// with PayloadWork::index_only).
template <class F>
void concatenate(const std::vector<EncodedView<F>>& parts, EncodedImage<F>& out, PayloadWork work = PayloadWork::pixels) {
  using Pixel = typename F::Pixel;
  std::uint64_t npix = 0, begin = 0, end = 0;
  bool first = true;
  ImageSize size;
  for (const auto& v : parts) {
    if (v.extent.empty()) continue;
    if (first) {
      size = v.size;
      begin = end = v.extent.begin;
      first = false;
    }
    if (v.size != size) throw Error("concatenate: image sizes differ: " + to_string(v.size) + " vs " + to_string(size));
    if (v.extent.begin != end)
      throw Error("concatenate: piece " + to_string(v.extent) + " does not follow the previous one, which ends at " +
                  std::to_string(end));
    end = v.extent.end;
    npix += v.npixels;
  }
  if (first) {
    if (parts.empty()) throw Error("concatenate: no pieces");
    out.begin(parts[0].size, parts[0].extent, 0);
    out.finish(0);
    return;
  }
  Pixel* px = out.begin(size, PixelRange{begin, end}, work == PayloadWork::pixels ? npix : 0);
  RunWriter w(out.runs_mut());
  std::uint64_t n = 0;
  for (const auto& v : parts) {
    if (v.extent.empty()) continue;
    for (std::size_t j = 0; j < v.nruns; ++j) {
      if (j % 2) w.full(v.runs[j]);
      else w.empty(v.runs[j]);
    }
    if (work == PayloadWork::pixels && v.npixels)
      std::memcpy(px + n, v.pixels, static_cast<std::size_t>(v.npixels) * sizeof(Pixel));
    n += v.npixels;
  }
  out.finish(n);
}

// ---------------------------------------------------------------------------
// Decoding

/// Writes the view's extent into `img` (empty pixels as F::empty_pixel());
/// pixels outside the extent are left alone.
template <class F>
void decode_into(const EncodedView<F>& v, Raster<F>& img) {
  if (img.size() != v.size)
    throw Error("decode: raster is " + to_string(img.size()) + ", encoded image is " + to_string(v.size));
  auto* dst = img.data() + v.extent.begin;
  const auto* src = v.pixels;
  const auto e = F::empty_pixel();
  for (std::size_t j = 0; j < v.nruns; ++j) {
    const std::size_t n = v.runs[j];
    if (j % 2 == 0) {
      std::fill(dst, dst + n, e);
    } else {
      std::memcpy(dst, src, n * sizeof(*src));
      src += n;
    }
    dst += n;
  }
}

/// A full raster of the view's image size; outside the extent it is empty.
template <class F>
Raster<F> decode(const EncodedView<F>& v) {
  Raster<F> img(v.size);
  decode_into(v, img);
  return img;
}

}  // namespace radixk
