#include "report/raster.hpp"

#include <png.h>

#include <cstring>
#include <memory>

#include "core/error.hpp"

namespace grainlab {

namespace {

void write_to_string(png_structp png, png_bytep data, png_size_t length) {
  static_cast<std::string*>(png_get_io_ptr(png))->append(reinterpret_cast<const char*>(data), length);
}
void flush_nothing(png_structp) {}
// libpng's messages go into the exception, not to stderr.
[[noreturn]] void on_error(png_structp png, png_const_charp) { png_longjmp(png, 1); }
void on_warning(png_structp, png_const_charp) {}

struct ReadCursor {
  const std::string* bytes;
  std::size_t pos;
};
void read_from_string(png_structp png, png_bytep out, png_size_t length) {
  auto* c = static_cast<ReadCursor*>(png_get_io_ptr(png));
  if (c->pos + length > c->bytes->size()) png_error(png, "truncated PNG");
  std::memcpy(out, c->bytes->data() + c->pos, length);
  c->pos += length;
}

}  // namespace

std::string encode_png(const Image& img) {
  if (img.width <= 0 || img.height <= 0 || img.rgb.size() != static_cast<std::size_t>(img.width) * img.height * 3)
    throw RunError("encode_png: the image has no pixels or a buffer of the wrong size");
  const auto out = std::make_unique<std::string>();  // changed after setjmp: on the heap
  png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, nullptr, on_error, on_warning);
  png_infop info = png ? png_create_info_struct(png) : nullptr;
  if (!png || !info) {
    png_destroy_write_struct(&png, &info);
    throw RunError("encode_png: libpng could not start");
  }
  if (setjmp(png_jmpbuf(png))) {
    png_destroy_write_struct(&png, &info);
    throw RunError("encode_png: libpng failed");
  }
  png_set_write_fn(png, out.get(), write_to_string, flush_nothing);
  png_set_IHDR(png, info, static_cast<png_uint_32>(img.width), static_cast<png_uint_32>(img.height), 8, PNG_COLOR_TYPE_RGB,
               PNG_INTERLACE_NONE, PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
  png_write_info(png, info);
  for (int y = 0; y < img.height; ++y) png_write_row(png, const_cast<png_bytep>(img.at(0, y)));
  png_write_end(png, nullptr);
  png_destroy_write_struct(&png, &info);
  return std::move(*out);
}

Image decode_png(const std::string& bytes) {
  if (bytes.size() < 8 || png_sig_cmp(reinterpret_cast<png_const_bytep>(bytes.data()), 0, 8) != 0)
    throw RunError("decode_png: not a PNG file");
  png_structp png = png_create_read_struct(PNG_LIBPNG_VER_STRING, nullptr, on_error, on_warning);
  png_infop info = png ? png_create_info_struct(png) : nullptr;
  if (!png || !info) {
    png_destroy_read_struct(&png, &info, nullptr);
    throw RunError("decode_png: libpng could not start");
  }
  // Objects changed after setjmp live on the heap: only the pointers (unchanged) are locals.
  const auto img = std::make_unique<Image>();
  const auto row = std::make_unique<std::vector<png_byte>>();
  if (setjmp(png_jmpbuf(png))) {
    png_destroy_read_struct(&png, &info, nullptr);
    throw RunError("decode_png: a damaged PNG file");
  }
  ReadCursor cursor{&bytes, 0};
  png_set_read_fn(png, &cursor, read_from_string);
  png_read_info(png, info);
  png_set_expand(png);
  png_set_strip_16(png);
  png_set_gray_to_rgb(png);
  png_set_add_alpha(png, 0xff, PNG_FILLER_AFTER);
  png_read_update_info(png, info);
  const int w = static_cast<int>(png_get_image_width(png, info)), h = static_cast<int>(png_get_image_height(png, info));
  img->resize(w, h);
  row->resize(png_get_rowbytes(png, info));
  for (int y = 0; y < h; ++y) {
    png_read_row(png, row->data(), nullptr);
    for (int x = 0; x < w; ++x) {
      const png_byte* p = &(*row)[4 * static_cast<std::size_t>(x)];
      const unsigned a = p[3];
      for (int c = 0; c < 3; ++c) img->at(x, y)[c] = static_cast<std::uint8_t>((p[c] * a + 255u * (255u - a)) / 255u);
    }
  }
  png_destroy_read_struct(&png, &info, nullptr);
  return std::move(*img);
}

std::string base64(const std::string& in) {
  static const char* t = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  out.reserve((in.size() + 2) / 3 * 4);
  std::size_t i = 0;
  for (; i + 2 < in.size(); i += 3) {
    const unsigned v = (static_cast<unsigned char>(in[i]) << 16) | (static_cast<unsigned char>(in[i + 1]) << 8) |
                       static_cast<unsigned char>(in[i + 2]);
    out += t[v >> 18];
    out += t[(v >> 12) & 63];
    out += t[(v >> 6) & 63];
    out += t[v & 63];
  }
  if (i < in.size()) {
    unsigned v = static_cast<unsigned char>(in[i]) << 16;
    if (i + 1 < in.size()) v |= static_cast<unsigned char>(in[i + 1]) << 8;
    out += t[v >> 18];
    out += t[(v >> 12) & 63];
    out += i + 1 < in.size() ? t[(v >> 6) & 63] : '=';
    out += '=';
  }
  return out;
}

}  // namespace grainlab
