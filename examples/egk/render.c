/* egk render: an X-ray or composited image of the kernels (paper section 5), written as PNG. */
#define _POSIX_C_SOURCE 200809L
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "cli.h"
#include "png_slice.h"

int command_render(cli_args* args) {
  if (!args->input) return usage_error("render needs an INPUT file", NULL);
  if (args->output_count != 1) return usage_error("render needs exactly one -o IMAGE.png", NULL);
  const egk_image_channel channel = args->channel;
  egk_context context = NULL;
  double seconds_read = 0.0;
  const int opened = open_input(args, &context, &seconds_read);
  if (opened != 0) return opened;
  egk_ensemble ensemble = NULL;
  int result = make_ensemble(context, args, args->fit.method, args->kernels_path, &ensemble, NULL);
  egk_image image = NULL;
  double* pixels = NULL;
  if (result == 0) {
    const egk_status status = egk_render(ensemble, &args->render, &image);
    if (status != EGK_OK) result = report_failure("render", status);
  }
  egk_image_info info;
  info.struct_size = sizeof info;
  if (result == 0 && (args->render.mode == EGK_RENDER_COMPOSITE)) {
    egk_image_get_info(image, &info);
    unsigned char* rgba = malloc(4 * (size_t)info.width * info.height);
    char message[512];
    if (!rgba) {
      result = report_failure("render", EGK_ERROR_OUT_OF_MEMORY);
    } else {
      egk_image_copy_rgba8(image, rgba, 0);
      if (egk_write_rgba_png(args->outputs[0], rgba, (int)info.width, (int)info.height, message,
                             sizeof message) != 0) {
        fprintf(stderr, "egk: %s\n", message);
        result = 1;
      }
    }
    free(rgba);
  } else if (result == 0) {
    egk_image_get_info(image, &info);
    const size_t count = (size_t)info.width * info.height;
    pixels = malloc(sizeof(double) * count);
    double* flipped = malloc(sizeof(double) * count);
    if (!pixels || !flipped) {
      result = report_failure("render", EGK_ERROR_OUT_OF_MEMORY);
    } else {
      egk_image_copy_channel(image, channel, pixels, count);
      double lo = INFINITY, hi = -INFINITY;
      for (size_t i = 0; i < count; ++i)
        lo = pixels[i] < lo ? pixels[i] : lo, hi = pixels[i] > hi ? pixels[i] : hi;
      /* the PNG writer takes row 0 at the bottom */
      for (unsigned j = 0; j < info.height; ++j)
        memcpy(flipped + (size_t)(info.height - 1 - j) * info.width, pixels + (size_t)j * info.width,
               sizeof(double) * info.width);
      char message[512];
      static const char* const names[] = {"xray weight", "xray value", "xray normalised"};
      if (egk_write_image_png(args->outputs[0], flipped, (int)info.width, (int)info.height, lo, hi,
                              names[channel], args->colorbar, message, sizeof message) != 0) {
        fprintf(stderr, "egk: %s\n", message);
        result = 1;
      }
    }
    free(flipped);
  }
  if (result == 0) {
    size_t kernels = 0;
    egk_ensemble_count(ensemble, &kernels);
    const char* mode = (args->render.mode == EGK_RENDER_COMPOSITE) ? "composite" : "xray";
    if (args->json)
      printf(
          "{\"input\": \"%s\", \"mode\": \"%s\", \"kernels\": %zu, \"size\": [%u, %u], "
          "\"pixel_size\": %.9g, \"seconds\": %.6f, \"has_values\": %s, \"output\": \"%s\"}\n",
          args->input, mode, kernels, info.width, info.height, info.pixel_size, info.seconds,
          args->values_missing ? "false" : "true", args->outputs[0]);
    else
      printf("rendered %zu kernels (%s) into %u x %u in %.3f s: wrote %s\n", kernels, mode, info.width,
             info.height, info.seconds, args->outputs[0]);
  }
  free(pixels);
  egk_image_release(image);
  egk_ensemble_release(ensemble);
  egk_context_release(context);
  return result;
}
