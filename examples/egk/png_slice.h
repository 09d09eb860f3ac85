/* Slice images: a perceptual colour map (viridis anchors), a colour bar with its range, libpng. */
#ifndef EGK_PNG_SLICE_H
#define EGK_PNG_SLICE_H

/* Writes the width x height slice (row 0 at the bottom) as a PNG: values mapped linearly from [lo, hi]
 * onto the colour map, points with mask == 0 (outside the mesh) grey, nearest-neighbour scaled so the
 * short side is >= 256 px, a colour bar on the right labelled with lo and hi. The range, the field name
 * and the slice size are also stored as tEXt chunks "egk:min", "egk:max", "egk:field", "egk:size".
 * Returns 0 on success, else -1 with a message in errbuf. */
int egk_write_slice_png(const char* path, const double* slice, const unsigned char* mask, int width,
                        int height, double lo, double hi, const char* field, char* errbuf, int errlen);

/* A rendered image (row 0 at the bottom) through the colour map: exactly width x height pixels, or with
 * `colorbar` the same pixels with the colour bar and its labels beside them (120 x 40 pixels more); the
 * same tEXt chunks as egk_write_slice_png. 0 or -1 with a message. */
int egk_write_image_png(const char* path, const double* values, int width, int height, double lo, double hi,
                        const char* field, int colorbar, char* errbuf, int errlen);

/* An RGBA image (row 0 at the top) as a PNG. 0 or -1 with a message. */
int egk_write_rgba_png(const char* path, const unsigned char* rgba, int width, int height, char* errbuf,
                       int errlen);

/* Colour map: t in [0,1] -> rgb. */
void egk_colormap(double t, unsigned char rgb[3]);

#endif
