#include "png_slice.h"

#include <egk/egk_plugin.h>
#include <errno.h>
#include <math.h>
#include <png.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* The library's viridis (egk_viridis) as bytes. */
void egk_colormap(double t, unsigned char rgb[3]) {
  double color[3];
  egk_viridis(t, color);
  for (int c = 0; c < 3; ++c) rgb[c] = (unsigned char)lround(255.0 * color[c]);
}

/* A 3x5 pixel font for the colour-bar labels: digits, '-', '.', 'e', '+'. */
static const char* glyph(char c) {
  switch (c) {
    case '0':
      return "111101101101111";
    case '1':
      return "010110010010111";
    case '2':
      return "111001111100111";
    case '3':
      return "111001111001111";
    case '4':
      return "101101111001001";
    case '5':
      return "111100111001111";
    case '6':
      return "111100111101111";
    case '7':
      return "111001001001001";
    case '8':
      return "111101111101111";
    case '9':
      return "111101111001111";
    case '-':
      return "000000111000000";
    case '+':
      return "000010111010000";
    case '.':
      return "000000000000010";
    case 'e':
      return "000111101110111";
    default:
      return "000000000000000";
  }
}

typedef struct canvas {
  int width, height;
  unsigned char* rgb; /* row 0 at the top */
} canvas;

static void put(canvas* c, int x, int y, const unsigned char rgb[3]) {
  if (x < 0 || y < 0 || x >= c->width || y >= c->height) return;
  memcpy(c->rgb + 3 * ((size_t)y * c->width + x), rgb, 3);
}

static void text(canvas* c, int x, int y, const char* s, int scale) {
  static const unsigned char white[3] = {235, 235, 235};
  for (; *s; ++s, x += 4 * scale) {
    const char* g = glyph(*s);
    for (int r = 0; r < 5; ++r)
      for (int col = 0; col < 3; ++col)
        if (g[3 * r + col] == '1')
          for (int dy = 0; dy < scale; ++dy)
            for (int dx = 0; dx < scale; ++dx) put(c, x + col * scale + dx, y + r * scale + dy, white);
  }
}

typedef struct png_job {
  const unsigned char* pixels;
  int width, height, channels;
  png_text* texts;
  int text_count;
} png_job;

/* egk_write_fn: the PNG into the temporary file egk_write_file gives (renamed over the target only if
 * every byte was written). */
static egk_status write_png_file(void* user, const char* temporary) {
  const png_job* job = (const png_job*)user;
  FILE* file = fopen(temporary, "wb");
  if (!file) return egk_plugin_error(EGK_ERROR_IO, "cannot write %s: %s", temporary, strerror(errno));
  png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, NULL, NULL, NULL);
  png_infop info = png ? png_create_info_struct(png) : NULL;
  if (!png || !info || setjmp(png_jmpbuf(png))) {
    png_destroy_write_struct(&png, &info);
    const int error = errno;
    fclose(file);
    return egk_plugin_error(EGK_ERROR_IO, "libpng failed writing the image: %s", strerror(error));
  }
  png_init_io(png, file);
  png_set_IHDR(png, info, (png_uint_32)job->width, (png_uint_32)job->height, 8,
               job->channels == 4 ? PNG_COLOR_TYPE_RGB_ALPHA : PNG_COLOR_TYPE_RGB, PNG_INTERLACE_NONE,
               PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
  if (job->text_count > 0) png_set_text(png, info, job->texts, job->text_count);
  png_write_info(png, info);
  for (int y = 0; y < job->height; ++y)
    png_write_row(png, (png_bytep)(job->pixels + (size_t)job->channels * y * job->width));
  png_write_end(png, NULL);
  png_destroy_write_struct(&png, &info);
  const int failed = fflush(file) != 0 || ferror(file);
  const int error = errno;
  if (fclose(file) != 0 || failed)
    return egk_plugin_error(EGK_ERROR_IO, "writing the image failed: %s", strerror(failed ? error : errno));
  return EGK_OK;
}

/* Writes rows of 8-bit pixels (3 or 4 channels, row 0 at the top) with optional text chunks, atomically
 * (egk_write_file: on failure an existing file keeps its content). 0 or -1 with a message. */
static int write_png(const char* path, const unsigned char* pixels, int width, int height, int channels,
                     png_text* texts, int text_count, char* errbuf, int errlen) {
  png_job job = {pixels, width, height, channels, texts, text_count};
  if (egk_write_file(path, write_png_file, &job) != EGK_OK) {
    snprintf(errbuf, (size_t)errlen, "%s: %s", path, egk_last_error_message());
    return -1;
  }
  return 0;
}

/* The values through the colour map, row 0 at the bottom, nearest-neighbour scaled so that the short side
 * is >= min_short_side px; with `decorated` in a margin with the colour bar and its labels, otherwise
 * exactly the scaled size. */
static int write_mapped_png(const char* path, const double* values, const unsigned char* mask, int width,
                            int height, double lo, double hi, const char* field, int min_short_side,
                            int decorated, char* errbuf, int errlen) {
  if (width < 1 || height < 1) {
    snprintf(errbuf, (size_t)errlen, "empty image");
    return -1;
  }
  const int short_side = width < height ? width : height;
  const int scale = short_side >= min_short_side ? 1 : (min_short_side + short_side - 1) / short_side;
  const int image_w = width * scale, image_h = height * scale;
  const int bar_x = image_w + 16, bar_w = 24, label_w = 80, top = decorated ? 20 : 0;
  canvas c = {decorated ? bar_x + bar_w + label_w : image_w, decorated ? image_h + 40 : image_h, NULL};
  c.rgb = calloc((size_t)c.width * c.height, 3);
  if (!c.rgb) {
    snprintf(errbuf, (size_t)errlen, "out of memory");
    return -1;
  }
  memset(c.rgb, 24, (size_t)c.width * c.height * 3);
  const double range = hi > lo ? hi - lo : 1.0;
  static const unsigned char grey[3] = {90, 90, 90};
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x) {
      unsigned char rgb[3];
      const size_t v = (size_t)y * width + x;
      if (mask && !mask[v])
        memcpy(rgb, grey, 3);
      else
        egk_colormap((values[v] - lo) / range, rgb);
      for (int dy = 0; dy < scale; ++dy)
        for (int dx = 0; dx < scale; ++dx) put(&c, x * scale + dx, top + image_h - 1 - (y * scale + dy), rgb);
    }
  if (decorated) {
    for (int y = 0; y < image_h; ++y) { /* colour bar: lo at the bottom, hi at the top */
      unsigned char rgb[3];
      egk_colormap(image_h > 1 ? (double)(image_h - 1 - y) / (image_h - 1) : 0.0, rgb);
      for (int x = 0; x < bar_w; ++x) put(&c, bar_x + x, top + y, rgb);
    }
    char label[32];
    snprintf(label, sizeof label, "%.3g", hi);
    text(&c, bar_x + bar_w + 6, top, label, 2);
    snprintf(label, sizeof label, "%.3g", lo);
    text(&c, bar_x + bar_w + 6, top + image_h - 10, label, 2);
  }

  char min_text[40], max_text[40], size_text[40];
  snprintf(min_text, sizeof min_text, "%.17g", lo);
  snprintf(max_text, sizeof max_text, "%.17g", hi);
  snprintf(size_text, sizeof size_text, "%dx%d", width, height);
  png_text texts[4] = {{PNG_TEXT_COMPRESSION_NONE, "egk:min", min_text, 0, 0, 0, 0},
                       {PNG_TEXT_COMPRESSION_NONE, "egk:max", max_text, 0, 0, 0, 0},
                       {PNG_TEXT_COMPRESSION_NONE, "egk:field", (char*)(field ? field : ""), 0, 0, 0, 0},
                       {PNG_TEXT_COMPRESSION_NONE, "egk:size", size_text, 0, 0, 0, 0}};
  const int result = write_png(path, c.rgb, c.width, c.height, 3, texts, 4, errbuf, errlen);
  free(c.rgb);
  return result;
}

int egk_write_slice_png(const char* path, const double* slice, const unsigned char* mask, int width,
                        int height, double lo, double hi, const char* field, char* errbuf, int errlen) {
  return write_mapped_png(path, slice, mask, width, height, lo, hi, field, 256, 1, errbuf, errlen);
}

int egk_write_image_png(const char* path, const double* values, int width, int height, double lo, double hi,
                        const char* field, int colorbar, char* errbuf, int errlen) {
  return write_mapped_png(path, values, NULL, width, height, lo, hi, field, 1, colorbar, errbuf, errlen);
}

int egk_write_rgba_png(const char* path, const unsigned char* rgba, int width, int height, char* errbuf,
                       int errlen) {
  return write_png(path, rgba, width, height, 4, NULL, 0, errbuf, errlen);
}
