/* rtc_sky.sl -- the world behind the terrain, and the display transform.
 * Written by RTC Terrain <version> for the scene "Mount Ruapehu (test)".
 * Compile with Aqsis 1.8:  aqsl rtc_sky.sl  (see docs/aqsis.md).
 * P is the pixel's raster position (x right, y down, whole pixels); the ray through the
 * pixel's centre has the world direction forward + sx * right + sy * up, where right and
 * up are already scaled by the tangents of the half field of view. The world's radiance
 * fills what the surfaces leave uncovered (1 - alpha); then the sRGB transfer function
 * (what Cycles' Standard view transform writes), so use Exposure 1 1. */

float rtc_srgb(float srgb_in)
{
    float srgb_x = clamp(srgb_in, 0, 1);
    float srgb_e = 0;
    if (srgb_x <= 0.0031308) {
        srgb_e = 12.92 * srgb_x;
    } else {
        srgb_e = 1.055 * pow(srgb_x, 1 / 2.4) - 0.055;
    }
    return srgb_e;
}

imager rtc_sky(
    color sky = color (0, 0, 0);
    string skymap = "";
    float haze_below_horizon = 0;
    color haze = color (0, 0, 0);
    float band = 0.03;
    vector forward = vector (0, 1, 0);
    vector right = vector (1, 0, 0);
    vector up = vector (0, 0, 1);
    float width = 1;
    float height = 1)
{
    float sx = 2 * (xcomp(P) + 0.5) / width - 1;
    float sy = 1 - 2 * (ycomp(P) + 0.5) / height;
    vector d = normalize(forward + sx * right + sy * up);
    color world = sky;
    if (skymap != "") {
        /* lat-long: s = 0.5 + atan(x, y) / 2pi (north at the centre, east to the right),
         * t = 0.5 - asin(z) / pi (zenith at the top) */
        float ss = 0.5 + atan(xcomp(d), ycomp(d)) / (2 * PI);
        float tt = 0.5 - asin(clamp(zcomp(d), -1, 1)) / PI;
        world = color texture(skymap, ss, tt, ss, tt, ss, tt, ss, tt);
    }
    if (haze_below_horizon > 0) {
        world = mix(world, haze, smoothstep(0, band, -zcomp(d)));
    }
    color lin = Ci + (1 - alpha) * world;
    float r_lin = comp(lin, 0);
    float g_lin = comp(lin, 1);
    float b_lin = comp(lin, 2);
    /* one call a statement: aqsl 1.8.4 gives every call of a user function in one
     * expression the first call's result */
    float r_out = rtc_srgb(r_lin);
    float g_out = rtc_srgb(g_lin);
    float b_out = rtc_srgb(b_lin);
    Ci = color (r_out, g_out, b_out);
    Oi = 1;
    alpha = 1;
}
