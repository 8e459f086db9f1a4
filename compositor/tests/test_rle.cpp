// Two-buffer RLE: encoding, decoding, views, box bands, validation.
#include <gtest/gtest.h>

#include <random>

#include "radixk/rle.hpp"
#include "test_util.hpp"

using namespace radixk;
using radixk::testing::random_boxes;
using radixk::testing::random_raster;

namespace {

// The canonical-index invariants, checked independently of validate_index.
template <class F>
void expect_canonical(const EncodedView<F>& v) {
  std::uint64_t total = 0, full = 0;
  for (std::size_t i = 0; i < v.nruns; ++i) {
    if (i > 0) {
      EXPECT_GT(v.runs[i], 0u) << "run " << i;
    }
    total += v.runs[i];
    if (i % 2) full += v.runs[i];
  }
  EXPECT_EQ(total, v.extent.size());
  EXPECT_EQ(full, v.npixels);
}

// Pixel (x, y) of a view, by walking the index: empty pixel when empty.
template <class F>
typename F::Pixel pixel_of(const EncodedView<F>& v, std::uint64_t linear) {
  std::uint64_t pos = v.extent.begin, pix = 0;
  for (std::size_t j = 0; j < v.nruns; ++j) {
    if (linear < pos + v.runs[j]) return j % 2 ? v.pixels[pix + (linear - pos)] : F::empty_pixel();
    pos += v.runs[j];
    if (j % 2) pix += v.runs[j];
  }
  ADD_FAILURE() << "pixel " << linear << " outside extent";
  return F::empty_pixel();
}

}  // namespace

TEST(Rle, EncodeDecodeRoundTripMatchesRasterInsideBoxes) {
  std::mt19937_64 rng(1);
  for (int iter = 0; iter < 200; ++iter) {
    const ImageSize size{1 + static_cast<std::int64_t>(rng() % 37), 1 + static_cast<std::int64_t>(rng() % 23)};
    Raster<RGBA32F> img = random_raster<RGBA32F>(size, rng, 0.3);
    const std::vector<Box> boxes = random_boxes(size, rng, 1 + rng() % 4);
    EncodedImage<RGBA32F> enc;
    encode(img, boxes, enc);
    validate(enc.view());
    expect_canonical(enc.view());
    Raster<RGBA32F> dec = decode(enc.view());
    for (std::int64_t y = 0; y < size.height; ++y)
      for (std::int64_t x = 0; x < size.width; ++x) {
        bool inside = false;
        for (const Box& b : boxes) inside = inside || b.contains(x, y);
        const auto expect = inside && !RGBA32F::empty(img.at(x, y)) ? img.at(x, y) : RGBA32F::empty_pixel();
        ASSERT_EQ(dec.at(x, y), expect) << "pixel (" << x << "," << y << ") size " << to_string(size);
      }
    EXPECT_EQ(enc.npixels() * sizeof(PixelRGBA32F), enc.view().pixel_bytes());
  }
}

TEST(Rle, EncodingNeverReadsOutsideTheBoxes) {
  // Poison every pixel outside the box with NaN: the pixel check would throw
  // if the encoder looked at one.
  const ImageSize size{64, 48};
  Raster<RGBA32F> img(size);
  const float nan = std::numeric_limits<float>::quiet_NaN();
  const Box box{10, 5, 30, 20};
  for (std::int64_t y = 0; y < size.height; ++y)
    for (std::int64_t x = 0; x < size.width; ++x)
      img.at(x, y) = box.contains(x, y) ? PixelRGBA32F{0.1f, 0.2f, 0.3f, 0.5f} : PixelRGBA32F{nan, nan, nan, nan};
  EncodedImage<RGBA32F> enc;
  ASSERT_NO_THROW(encode(img, {box}, enc));
  EXPECT_EQ(enc.npixels(), box.area());
  // Rows 5..19 each contribute one nonempty run: 1 leading empty + 15 * 2 runs.
  EXPECT_EQ(enc.runs().size(), 1u + 2u * 15u);
  // The same raster with a box that covers a NaN pixel is rejected, naming it.
  try {
    encode(img, {Box{9, 5, 30, 20}}, enc);
    FAIL() << "NaN pixel accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("(9, 5)"), std::string::npos) << e.what();
  }
}

TEST(Rle, EmptyPixelsInsideBoxesAreCompressed) {
  const ImageSize size{10, 4};
  Raster<RGBA32F> img(size);
  img.at(2, 1) = {0.5f, 0, 0, 0.5f};
  img.at(3, 1) = {0.5f, 0, 0, 0.5f};
  EncodedImage<RGBA32F> enc;
  encode(img, {Box{0, 0, 10, 4}}, enc);
  ASSERT_EQ(enc.runs(), (std::vector<RunCount>{12, 2, 26}));
  EXPECT_EQ(enc.npixels(), 2u);
  // Compression ratio as defined: raster bytes / encoded bytes.
  EXPECT_EQ(enc.view().raster_bytes(), 40u * 16u);
  EXPECT_EQ(enc.view().encoded_bytes(), 3u * 4u + 2u * 16u);
}

TEST(Rle, RunsCrossRowEndsAndEmptyRowsCostOneCount) {
  const ImageSize size{8, 1000};
  Raster<RGBA32F> img(size);
  for (std::int64_t x = 0; x < 8; ++x) {
    img.at(x, 500) = {0.1f, 0.1f, 0.1f, 0.2f};
    img.at(x, 501) = {0.1f, 0.1f, 0.1f, 0.2f};
  }
  EncodedImage<RGBA32F> enc;
  encode(img, {Box{0, 0, 8, 1000}}, enc);
  EXPECT_EQ(enc.runs(), (std::vector<RunCount>{500 * 8, 16, 498 * 8}));
}

TEST(Rle, EmptyAndFullImages) {
  const ImageSize size{5, 3};
  Raster<RGBA32F> img(size);
  EncodedImage<RGBA32F> enc;
  encode(img, {}, enc);
  EXPECT_EQ(enc.runs(), (std::vector<RunCount>{15}));
  EXPECT_EQ(enc.npixels(), 0u);
  encode(img, {Box{0, 0, 5, 3}}, enc);
  EXPECT_EQ(enc.runs(), (std::vector<RunCount>{15}));
  for (std::int64_t y = 0; y < 3; ++y)
    for (std::int64_t x = 0; x < 5; ++x) img.at(x, y) = {0, 0, 0, 1};
  encode(img, {Box{0, 0, 5, 3}}, enc);
  EXPECT_EQ(enc.runs(), (std::vector<RunCount>{0, 15}));
  const ImageSize one{1, 1};
  Raster<RGBA32F> px(one);
  px.at(0, 0) = {0.5f, 0.5f, 0.5f, 0.5f};
  encode(px, {Box{0, 0, 1, 1}}, enc);
  EXPECT_EQ(enc.runs(), (std::vector<RunCount>{0, 1}));
}

TEST(Rle, OverlappingBoxesEncodeTheirUnionOnce) {
  const ImageSize size{20, 20};
  Raster<RGBA32F> img(size);
  for (std::int64_t y = 0; y < 20; ++y)
    for (std::int64_t x = 0; x < 20; ++x) img.at(x, y) = {0.2f, 0.2f, 0.2f, 0.4f};
  const std::vector<Box> boxes{{0, 0, 10, 10}, {5, 5, 15, 15}, {5, 5, 15, 15}, {2, 2, 3, 3}};
  EncodedImage<RGBA32F> enc;
  encode(img, boxes, enc);
  EXPECT_EQ(enc.npixels(), 100u + 100u - 25u);
  EXPECT_EQ(union_area(boxes), 175u);
}

TEST(Rle, BoxesOutsideTheImageAreRejected) {
  const ImageSize size{10, 10};
  Raster<RGBA32F> img(size);
  EncodedImage<RGBA32F> enc;
  for (const Box& b : {Box{-1, 0, 5, 5}, Box{0, 0, 11, 5}, Box{0, 0, 5, 11}, Box{5, 0, 4, 5}, Box{0, 3, 5, 2}}) {
    try {
      encode(img, {b}, enc);
      FAIL() << "accepted " << to_string(b);
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find(to_string(b)), std::string::npos) << e.what();
    }
  }
  EXPECT_THROW(Raster<RGBA32F>(ImageSize{0, 5}), Error);
  EXPECT_THROW(Raster<RGBA32F>(ImageSize{5, -1}), Error);
}

TEST(Rle, InvalidPixelsAreRejectedByPolicy) {
  const ImageSize size{4, 1};
  EncodedImage<RGBA32F> enc;
  const float inf = std::numeric_limits<float>::infinity();
  for (const PixelRGBA32F p : {PixelRGBA32F{0, 0, 0, 1.5f}, PixelRGBA32F{-0.1f, 0, 0, 0.5f},
                               PixelRGBA32F{inf, 0, 0, 0.5f}, PixelRGBA32F{0.1f, 0, 0, inf}}) {
    Raster<RGBA32F> img(size);
    img.at(2, 0) = p;
    EXPECT_THROW(encode(img, {Box{0, 0, 4, 1}}, enc), Error);
    EncodeOptions off;
    off.check_pixels = false;
    EXPECT_NO_THROW(encode(img, {Box{0, 0, 4, 1}}, enc, off));
  }
  // A NaN alpha would test "empty" (not > 0): it is rejected, not dropped.
  Raster<RGBA32F> img(size);
  img.at(1, 0) = {0.1f, 0.1f, 0.1f, std::numeric_limits<float>::quiet_NaN()};
  EXPECT_THROW(encode(img, {Box{0, 0, 4, 1}}, enc), Error);
  // Outside the boxes it is never read, so it is no error there.
  EXPECT_NO_THROW(encode(img, {Box{2, 0, 4, 1}}, enc));
  // Depth: a NaN depth is rejected; +infinity is empty.
  Raster<RGBAZ32F> z(size);
  z.at(0, 0) = {0.1f, 0.1f, 0.1f, 1.0f, std::numeric_limits<float>::quiet_NaN()};
  EncodedImage<RGBAZ32F> ez;
  EXPECT_THROW(encode(z, {Box{0, 0, 4, 1}}, ez), Error);
  z.at(0, 0) = {0.1f, 0.1f, 0.1f, 1.0f, inf};
  encode(z, {Box{0, 0, 4, 1}}, ez);
  EXPECT_EQ(ez.npixels(), 0u);
  z.at(0, 0) = {std::numeric_limits<float>::quiet_NaN(), 0.1f, 0.1f, 1.0f, 0.5f};
  EXPECT_THROW(encode(z, {Box{0, 0, 4, 1}}, ez), Error);
}

TEST(Rle, ViewsMatchTheParentAndCopyNoPixels) {
  std::mt19937_64 rng(7);
  for (int iter = 0; iter < 300; ++iter) {
    const ImageSize size{1 + static_cast<std::int64_t>(rng() % 29), 1 + static_cast<std::int64_t>(rng() % 17)};
    Raster<RGBA32F> img = random_raster<RGBA32F>(size, rng, 0.5);
    EncodedImage<RGBA32F> enc;
    encode(img, random_boxes(size, rng, 1 + rng() % 3), enc);
    // Random ascending cuts, some inside rows, some at row ends, some empty.
    const std::uint64_t n = size.pixels();
    std::vector<std::uint64_t> cuts{0, n};
    for (int c = 0; c < 4; ++c) cuts.push_back(rng() % (n + 1));
    std::sort(cuts.begin(), cuts.end());
    std::vector<PixelRange> pieces;
    for (std::size_t i = 0; i + 1 < cuts.size(); ++i) pieces.push_back({cuts[i], cuts[i + 1]});
    std::vector<SubImage<RGBA32F>> views(pieces.size());
    split(enc.view(), pieces.data(), pieces.size(), views.data());
    std::uint64_t total = 0;
    for (std::size_t i = 0; i < pieces.size(); ++i) {
      const EncodedView<RGBA32F> v = views[i].view();
      validate(v);
      expect_canonical(v);
      total += v.npixels;
      if (v.npixels) {
        // Zero copy: the view's pixels lie inside the parent's buffer.
        EXPECT_GE(v.pixels, enc.pixels());
        EXPECT_LE(v.pixels + v.npixels, enc.pixels() + enc.npixels());
      }
      for (std::uint64_t q = v.extent.begin; q < v.extent.end; ++q)
        ASSERT_EQ(pixel_of(v, q), pixel_of(enc.view(), q)) << "piece " << i << " pixel " << q;
    }
    EXPECT_EQ(total, enc.npixels());
  }
}

TEST(Rle, ViewAllocatesNoPixelMemory) {
  // Count allocations through the pixel allocator: a view makes none.
  struct Counter {
    int allocs = 0;
  } counter;
  PixelAllocator alloc;
  alloc.ctx = &counter;
  alloc.allocate = [](std::size_t bytes, void* ctx) -> void* {
    ++static_cast<Counter*>(ctx)->allocs;
    return ::operator new(bytes);
  };
  alloc.deallocate = [](void* p, std::size_t, void*) { ::operator delete(p); };
  const ImageSize size{100, 100};
  Raster<RGBA32F> img(size);
  for (std::int64_t y = 0; y < 100; ++y)
    for (std::int64_t x = 0; x < 100; ++x) img.at(x, y) = {0.1f, 0.1f, 0.1f, 0.5f};
  EncodedImage<RGBA32F> enc(&alloc);
  encode(img, {Box{10, 10, 90, 90}}, enc);
  EXPECT_EQ(counter.allocs, 1);
  SubImage<RGBA32F> v;
  take_view(enc.view(), row_range(size, 20, 40), v);
  take_view(enc.view(), PixelRange{2050, 7777}, v);
  EXPECT_EQ(counter.allocs, 1);
  // 2050 is row 20, column 50: 10 box rows of 80 pixels and 40 pixels of row 20 precede it.
  EXPECT_EQ(v.view().pixels, enc.pixels() + 840);
}

TEST(Rle, SplitRejectsPiecesOutsideOrOutOfOrder) {
  const ImageSize size{10, 10};
  Raster<RGBA32F> img(size);
  EncodedImage<RGBA32F> enc;
  encode(img, {}, enc);
  std::vector<SubImage<RGBA32F>> v(2);
  const std::vector<PixelRange> bad1{{0, 50}, {40, 60}};
  EXPECT_THROW(split(enc.view(), bad1.data(), 2, v.data()), Error);
  const std::vector<PixelRange> bad2{{0, 101}};
  EXPECT_THROW(split(enc.view(), bad2.data(), 1, v.data()), Error);
}

TEST(Rle, IndexOnlyEncodingMatchesTheRealIndexForDenseBoxes) {
  std::mt19937_64 rng(3);
  for (int iter = 0; iter < 100; ++iter) {
    const ImageSize size{1 + static_cast<std::int64_t>(rng() % 50), 1 + static_cast<std::int64_t>(rng() % 50)};
    Raster<RGBA32F> img(size);
    for (std::int64_t y = 0; y < size.height; ++y)
      for (std::int64_t x = 0; x < size.width; ++x) img.at(x, y) = {0.1f, 0.1f, 0.1f, 0.3f};
    const std::vector<Box> boxes = random_boxes(size, rng, 1 + rng() % 4);
    EncodedImage<RGBA32F> real, modeled;
    encode(img, boxes, real);
    encode_index_only(size, boxes, modeled);
    EXPECT_EQ(real.runs(), modeled.runs());
    EXPECT_EQ(real.npixels(), modeled.npixels());
    EXPECT_EQ(modeled.pixel_capacity(), 0u);
  }
}

TEST(Rle, IndexOnlySpansMatchesTheRealIndexOfThoseSpans) {
  std::mt19937_64 rng(9);
  for (int iter = 0; iter < 100; ++iter) {
    const ImageSize size{1 + static_cast<std::int64_t>(rng() % 50), 1 + static_cast<std::int64_t>(rng() % 50)};
    const std::int64_t y0 = static_cast<std::int64_t>(rng() % static_cast<std::uint64_t>(size.height));
    const std::int64_t n = 1 + static_cast<std::int64_t>(rng() % static_cast<std::uint64_t>(size.height - y0));
    std::vector<std::size_t> start{0};
    std::vector<std::pair<std::int64_t, std::int64_t>> spans;
    Raster<RGBA32F> img(size);  // nonempty exactly on the spans
    for (std::int64_t i = 0; i < n; ++i) {
      std::int64_t x = static_cast<std::int64_t>(rng() % 3);  // spans may touch (x == previous end)
      while (x < size.width && rng() % 4 != 0) {
        const std::int64_t e = std::min(size.width, x + 1 + static_cast<std::int64_t>(rng() % 6));
        spans.emplace_back(x, e);
        for (std::int64_t c = x; c < e; ++c) img.at(c, y0 + i) = {0.1f, 0.1f, 0.1f, 0.3f};
        x = e + static_cast<std::int64_t>(rng() % 4);
      }
      start.push_back(spans.size());
    }
    EncodedImage<RGBA32F> real, modeled;
    encode(img, {Box{0, 0, size.width, size.height}}, real);
    encode_index_only_spans(size, y0, start, spans, modeled);
    EXPECT_EQ(real.runs(), modeled.runs());
    EXPECT_EQ(real.npixels(), modeled.npixels());
    EXPECT_EQ(modeled.pixel_capacity(), 0u);
  }
  EncodedImage<RGBA32F> bad, none;
  using S = std::vector<std::pair<std::int64_t, std::int64_t>>;
  EXPECT_THROW(encode_index_only_spans(ImageSize{4, 4}, 3, {0, 1, 2}, S{{0, 1}, {0, 1}}, bad), Error);  // rows out
  EXPECT_THROW(encode_index_only_spans(ImageSize{4, 4}, 0, {0, 1}, S{{2, 5}}, bad), Error);             // too wide
  EXPECT_THROW(encode_index_only_spans(ImageSize{4, 4}, 0, {0, 1}, S{{2, 2}}, bad), Error);             // empty span
  EXPECT_THROW(encode_index_only_spans(ImageSize{4, 4}, 0, {0, 2}, S{{2, 3}, {0, 1}}, bad), Error);     // unsorted
  EXPECT_THROW(encode_index_only_spans(ImageSize{4, 4}, 0, {0, 2}, S{{0, 3}, {2, 4}}, bad), Error);     // overlap
  EXPECT_THROW(encode_index_only_spans(ImageSize{4, 4}, 0, {0, 1}, S{{0, 1}, {2, 3}}, bad), Error);     // count
  encode_index_only_spans(ImageSize{4, 4}, 0, {}, S{}, none);
  EXPECT_EQ(none.npixels(), 0u);
}

TEST(Rle, ValidateIndexNamesTheProblem) {
  const std::vector<RunCount> sum_short{3, 2};
  EXPECT_THROW(validate_index(sum_short.data(), 2, 10, 2), Error);
  const std::vector<RunCount> zero_mid{3, 0, 7};
  EXPECT_THROW(validate_index(zero_mid.data(), 3, 10, 0), Error);
  const std::vector<RunCount> wrong_pixels{3, 2, 5};
  EXPECT_THROW(validate_index(wrong_pixels.data(), 3, 10, 3), Error);
  EXPECT_NO_THROW(validate_index(wrong_pixels.data(), 3, 10, 2));
  EXPECT_THROW(validate_index(nullptr, 0, 10, 0), Error);
  EXPECT_NO_THROW(validate_index(nullptr, 0, 0, 0));
}
